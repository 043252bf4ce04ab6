"""The shared core below `pipeline` and `model`: small, dependency-light helpers both use (lazy
package facades, ...). It imports neither of them, nor any heavy dependency at import time."""
