"""Outline refinement: where an object's outline and each cast shadow's outline cross between pixel centres.

``render(refine_outlines=True)`` locates, to 1/1331 of a pixel, where a mask
that changes between two neighbouring pixel centres changes along the segment
between them, with sub-pixel rays (see :func:`crossings`).
"""

from __future__ import annotations

import numpy as np

from ._integrator import shade
from ._surface import Rays, find_hits
from ._world import World

__all__ = ["crossings", "probe", "sees_object"]

# an outline crossing is found in rounds of this many samples along its segment (or its bracket of the
# round before): three rounds locate it to 1/1331 of a pixel with 30 rays, in three ray casts for every
# crossing at once (a bisection took ten, each a call with its own fixed cost)
_CROSSING_SAMPLES = 10
_CROSSING_ROUNDS = 3


def probe(world: World, rays, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """What the rays through sub-pixel points (``rows``, ``cols``: pixel units, 0 at the image's top-left
    corner) see: (sees an object (k,), in each light's shadow (k, L)).

    ``rays(rows, cols)`` gives the unit directions of those points (first of what it returns).
    """
    unit = rays(rows[:, None], cols[:, None])[0]
    eye = np.asarray(world.scene.camera.eye, dtype=np.float32)
    shaded = shade(world, Rays(origins=np.broadcast_to(eye, unit.shape), directions=unit), bounce=False)
    hits = shaded.hits
    obj = np.zeros(len(unit), bool)
    shadow = np.zeros((len(unit), len(world.scene.lights)), bool)
    obj[hits.index] = hits.object_id >= 0
    shadow[hits.index] = shaded.shadow
    return obj, shadow


def sees_object(world: World, rays, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Whether the rays through sub-pixel points (see `probe`) hit an object (not the ground).

    A ray cast only, unless a technique may move or discard hits (then its hits are resolved).
    """
    unit = rays(rows[:, None], cols[:, None])[0]
    eye = np.asarray(world.scene.camera.eye, dtype=np.float32)
    origins = np.broadcast_to(eye, unit.shape)
    seen = np.zeros(len(unit), bool)
    if any(e.technique.moves_hits for e in world.entries):
        hits = find_hits(world, Rays(origins=origins, directions=unit))
        seen[hits.index] = hits.object_id >= 0
        return seen
    cast = world.cast(origins, unit)
    hit = np.isfinite(cast["t_hit"])
    seen[hit] = world.object_ids(world.gid_to_entry[cast["geometry_ids"][hit].astype(np.int64)]) >= 0
    return seen


def crossings(masks: tuple[np.ndarray, ...], probe, *, where: np.ndarray | None = None) -> tuple[tuple, int]:
    """Where the outlines of ``masks`` cross between neighbouring pixel centres, all masks at once.

    Parameters
    ----------
    masks : tuple of ndarray
        Masks at pixel centres, each (H, W) or (H, W, L).
    probe : callable
        ``probe(rows, cols)`` evaluates every mask at sub-pixel points: a tuple
        of one array per mask, (k,) or (k, L).
    where : ndarray of shape (H, W), bool, optional
        Only crossings between two pixels both in ``where`` (the rest stay NaN).

    Returns
    -------
    tables : tuple
        Per mask, its along-row and along-column crossing tables (see
        ``RenderResult.object_crossings``), layered like the mask.
    count : int
        Crossings located.

    Notes
    -----
    Each round samples every crossing's bracket at ``_CROSSING_SAMPLES``
    points in one probe and keeps the sub-interval where the mask changes
    first; the result is the middle of the last bracket. Thin features that
    change twice inside one segment keep the first change.
    """
    f32 = np.float32
    # every crossing: (mask index, axis, row, col, layer, value at the first centre)
    found = []
    tables: list[list[np.ndarray]] = []
    for k, mask in enumerate(masks):
        m = mask if mask.ndim == 3 else mask[..., None]
        pair = []
        for axis in (1, 0):  # along a row (between columns c, c+1), then along a column
            a = m[:, :-1] if axis == 1 else m[:-1, :]
            b = m[:, 1:] if axis == 1 else m[1:, :]
            pair.append(np.full(a.shape, np.nan, f32))
            change = a != b
            if where is not None:
                wa = where[:, :-1] if axis == 1 else where[:-1, :]
                wb = where[:, 1:] if axis == 1 else where[1:, :]
                change &= (wa & wb)[..., None]
            r, c, layer = np.nonzero(change)
            found.append((k, axis, r, c, layer, a[r, c, layer]))
        tables.append(pair)
    total = sum(len(f[2]) for f in found)
    if total:
        lo = [np.zeros(len(f[2])) for f in found]
        width = 1.0
        for _ in range(_CROSSING_ROUNDS):
            t = np.arange(1, _CROSSING_SAMPLES + 1) / (_CROSSING_SAMPLES + 1)  # interior samples of a bracket
            step = width / (_CROSSING_SAMPLES + 1)
            rows, cols = [], []
            for (_, axis, r, c, _, _), start in zip(found, lo):
                offset = start[:, None] + width * t[None, :]
                along = (offset if axis == 0 else 0.0, offset if axis == 1 else 0.0)
                rows.append(np.broadcast_to(r[:, None] + 0.5 + along[0], offset.shape).ravel())
                cols.append(np.broadcast_to(c[:, None] + 0.5 + along[1], offset.shape).ravel())
            seen = probe(np.concatenate(rows), np.concatenate(cols))
            at = 0
            for i, (k, axis, r, c, layer, first) in enumerate(found):
                n = len(r) * _CROSSING_SAMPLES
                values = np.asarray(seen[k])[at : at + n]
                at += n
                if values.ndim == 2:  # one column per light: each crossing reads its own
                    values = values.reshape(len(r), _CROSSING_SAMPLES, values.shape[1])[np.arange(len(r)), :, layer]
                else:
                    values = values.reshape(len(r), _CROSSING_SAMPLES)
                changed = values != first[:, None]
                # the bracket ends at the first sample past the change (the segment's end when none is)
                j = np.where(changed.any(axis=1), changed.argmax(axis=1), _CROSSING_SAMPLES)
                lo[i] = lo[i] + j * step
            width = step
        for (k, axis, r, c, layer, _), start in zip(found, lo):
            tables[k][0 if axis == 1 else 1][r, c, layer] = start + 0.5 * width
    out = tuple(
        (pair[0], pair[1]) if masks[k].ndim == 3 else (pair[0][..., 0], pair[1][..., 0])
        for k, pair in enumerate(tables)
    )
    return out, total
