"""One torch thread: the test networks are tiny, and on a shared machine extra OpenMP threads
mostly wait for each other (measured ~10x slower steps with two)."""

import torch
torch.set_num_threads(1)
