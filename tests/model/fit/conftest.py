"""One torch thread (the body model is evaluated once here; on a shared machine extra OpenMP
threads mostly wait for each other)."""

import torch
torch.set_num_threads(1)
