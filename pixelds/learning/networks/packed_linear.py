"""A linear layer that keeps an MKL-packed copy of its weight for repeated CPU inference.

Why: the kernel decoder's first layer has ~35M weights and, at action selection, only R rows (the R
rotations of one state). For so few rows MKL's sgemm spends most of its time re-packing the whole weight
matrix on every call: 12 ms for 8 rows against 3.5 ms for one. Packed once, the product alone takes
~8 ms; inside network (d) the greedy action went from 80 to 70 ms in an A/B on our 2-core CPU.

Packing costs about as much as one product, so it is done only when it will be reused: when the same
weights (same tensor version) and the same row count come a second time in a row, in no-grad mode, with
no train/eval switch in between. Evaluation, which runs hundreds of actions on fixed weights, packs once
per primitive; online training, which switches to eval mode for each action and back, never does.
Gradients, autocast, CUDA, torch.compile graphs and torch builds without MKL take the ordinary
``F.linear`` path, and the result equals it up to float summation order. The packed copy lives outside
the state dict and is never saved, pickled or deep-copied.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

# Row counts worth packing for: below 4 MKL's matrix-vector path is already as fast as a packed product,
# above 32 its per-call packing is a small share of the product.
MIN_ROWS, MAX_ROWS = 4, 32


def mkl_packing_available() -> bool:
    """Whether this torch build has MKL's packed-weight linear ops (x86 builds from PyPI do)."""
    try:
        return bool(
            torch.backends.mkl.is_available()
            and hasattr(torch.ops.mkl, "_mkl_reorder_linear_weight")
            and hasattr(torch.ops.mkl, "_mkl_linear")
        )
    except (AttributeError, RuntimeError):
        return False


_AVAILABLE = mkl_packing_available()


class _PackCache:
    """Last-seen key and the (key, packed weight) entry; copies and unpickled modules start empty."""

    def __init__(self) -> None:
        self.seen: tuple | None = None
        self.entry: tuple[tuple, torch.Tensor] | None = None

    def clear(self) -> None:
        self.seen = self.entry = None

    def __deepcopy__(self, memo: dict) -> _PackCache:
        return _PackCache()

    def __reduce__(self) -> tuple:
        return (_PackCache, ())


class PackedInferenceLinear(nn.Linear):
    """``nn.Linear`` (same parameters and state-dict keys) with a packed-weight path for CPU inference.

    The packed copy follows the weight's version counter (optimizer steps, ``load_state_dict``, in-place
    ops on the parameter) and is dropped when the module switches between train and eval mode; an edit
    through ``weight.data`` bypasses the counter and is only seen after such a switch.
    """

    def __init__(self, in_features: int, out_features: int, bias: bool = True) -> None:
        super().__init__(in_features, out_features, bias)
        self._pack_cache = _PackCache()
        self.packs = 0  # how many times the weight was packed (for tests and benchmarks)

    def train(self, mode: bool = True) -> PackedInferenceLinear:
        # Online training switches to eval for each action and back: packing would never be reused there,
        # and the 140 MB copy should not outlive an evaluation.
        if mode != self.training:
            self._pack_cache.clear()
        return super().train(mode)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        key = self._pack_key(x)
        if key is None:
            return F.linear(x, self.weight, self.bias)
        cache = self._pack_cache
        entry = cache.entry
        if entry is None or entry[0] != key:
            if cache.seen != key:  # first sighting: remember it, pack only if it comes again
                cache.seen = key
                return F.linear(x, self.weight, self.bias)
            cache.entry = entry = None  # release the old copy before making the new one
            entry = (key, torch.ops.mkl._mkl_reorder_linear_weight(self.weight.detach(), key[2]))
            cache.entry = entry  # one assignment: a concurrent caller sees the old entry or the new one
            self.packs += 1
        return torch.ops.mkl._mkl_linear(x, entry[1], self.weight.detach(), self.bias, key[2])

    def _pack_key(self, x: torch.Tensor) -> tuple | None:
        w = self.weight
        if not _AVAILABLE or torch.is_grad_enabled() or torch.is_autocast_enabled("cpu"):
            return None
        if torch.compiler.is_compiling() or w.is_inference():  # no cache state in graphs; no version counter
            return None
        if w.device.type != "cpu" or w.dtype != torch.float32 or x.dtype != torch.float32 or x.dim() != 2:
            return None
        rows = x.shape[0]
        if not MIN_ROWS <= rows <= MAX_ROWS or not w.is_contiguous():
            return None
        # An optimizer step or load_state_dict changes the weight in place and bumps its version.
        return (w.data_ptr(), w._version, rows)
