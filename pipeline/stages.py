"""The product's stage kinds: importing this module registers them all."""
