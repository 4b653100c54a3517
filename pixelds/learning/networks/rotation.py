"""Batched image rotation in torch, following the convention of :func:`pixelds.geometry.rotate_image`.

``rotate_image(img, theta)`` gives ``out[q] = img[c + R(theta) (q - c)]`` in (row, col) pixel
coordinates, ``c`` the image centre, bilinear, zero outside. :func:`rotate_batch` computes exactly that
with one ``affine_grid`` + ``grid_sample`` call for a whole batch, each image with its own angle, so the
R rotations of the thesis FCNs run as a single batch of B*R images.

Padding rule (thesis 3.3: "padded with zeros to the size of its diagonal, 128 x 128"): the padded side is
the smallest multiple of 8 that is >= ceil(pixels * sqrt(2)). A multiple of 8 keeps the 2x downsampling
of the input pyramid and the 2x2 max pool of the kernel decoder exact (and suits GPU tiling); 90 -> 128,
64 -> 96. Padding is symmetric when ``padded - pixels`` is even (always so for even ``pixels``), and then
the rotation centre of the padded image is exactly the centre of the heightmap. For odd ``pixels`` the
extra row/column goes at the end; the rotation centre is then half a pixel off the heightmap centre, which
changes nothing for a translation-equivariant network since the output is rotated back about the same
point before it is cropped.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F


def padded_size(pixels: int, multiple: int = 8) -> int:
    """Side of the zero-padded square that holds every rotation of a ``pixels`` x ``pixels`` image."""
    diagonal = math.isqrt(2 * pixels * pixels - 1) + 1  # exact integer ceil(pixels * sqrt(2))
    return -(-diagonal // multiple) * multiple


def pad_amounts(pixels: int, padded: int) -> tuple[int, int]:
    """(before, after) zero padding on each axis that turns ``pixels`` into ``padded``."""
    before = (padded - pixels) // 2
    return before, padded - pixels - before


def rotation_angles(num_rotations: int, device: torch.device | str | None = None) -> torch.Tensor:
    """Gripper yaws ``i * pi / R`` of rotation indices 0..R-1 (float32)."""
    return torch.arange(num_rotations, device=device, dtype=torch.float32) * (math.pi / num_rotations)


def rotate_batch(images: torch.Tensor, thetas: torch.Tensor) -> torch.Tensor:
    """Rotate each image of ``images`` (N, C, H, W) into the frame of yaw ``thetas[n]`` (N,).

    Same convention as ``pixelds.geometry.rotate_image(order=1)``: ``out[q] = img[c + R(theta)(q - c)]``
    about the image centre, bilinear, zero outside. In the output a gripper of yaw ``theta`` has its jaw
    axis along +row; ``rotate_batch(rotate_batch(x, t), -t)`` brings a map back (up to interpolation).
    """
    if images.dim() != 4:
        raise ValueError(f"rotate_batch: images must be (N, C, H, W), got shape {tuple(images.shape)}")
    n, _, h, w = images.shape
    if thetas.shape != (n,):
        raise ValueError(f"rotate_batch: thetas must be ({n},), got shape {tuple(thetas.shape)}")
    # grid_sample wants float32/64 grids; build the grid in float32 at least and sample in the image dtype.
    grid_dtype = images.dtype if images.dtype == torch.float64 else torch.float32
    t = thetas.to(device=images.device, dtype=grid_dtype)
    c, s = torch.cos(t), torch.sin(t)
    zero = torch.zeros_like(t)
    # affine_grid works in normalised (x = col, y = row) coordinates with align_corners=False, i.e.
    # x = 2 * (col - (W - 1) / 2) / W. Writing src = c + R(theta) q in those units gives
    #   src_x = cos * x + sin * (H / W) * y,   src_y = -sin * (W / H) * x + cos * y.
    matrix = torch.stack(
        [torch.stack([c, s * (h / w), zero], dim=-1), torch.stack([-s * (w / h), c, zero], dim=-1)], dim=1
    )
    grid = F.affine_grid(matrix, [n, 1, h, w], align_corners=False)
    out = F.grid_sample(
        images.to(grid_dtype), grid, mode="bilinear", padding_mode="zeros", align_corners=False
    )
    return out.to(images.dtype)
