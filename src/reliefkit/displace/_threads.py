"""Independent compiled passes of one displacement run side by side, one thread each.

The kernels of ``_kernels`` release the GIL, so two of them called from two
threads run on two cores: the welded and the UV topology of a subdivision, the
heights and the directions of a displacement, the two halves of the normals.
Small meshes take one thread: below :data:`PARALLEL_FACES` a thread's start
costs more than it saves.
"""

from __future__ import annotations

import os
import threading

__all__ = ["PARALLEL_FACES", "concurrently", "parallel"]

#: Faces below which the passes of a mesh run one after the other (a second core would save < ~20 ms).
PARALLEL_FACES = 400_000


def parallel(n_faces: int) -> bool:
    """Whether passes over a mesh of ``n_faces`` faces are worth running on two cores (and two exist)."""
    return n_faces >= PARALLEL_FACES and (os.cpu_count() or 1) >= 2


def concurrently(*calls, threads: bool = True) -> None:
    """Run ``calls``: the first in this thread, each other one in its own; re-raise the first error.

    With ``threads=False`` they run one after the other in this thread, in order.
    """
    if not threads:
        for call in calls:
            call()
        return
    errors: list[BaseException] = []

    def run(call) -> None:
        try:
            call()
        except BaseException as exc:  # re-raised in the caller's thread below
            errors.append(exc)

    workers = [threading.Thread(target=run, args=(call,), name="reliefkit-displace", daemon=True) for call in calls[1:]]
    for worker in workers:
        worker.start()
    try:
        calls[0]()
    finally:
        for worker in workers:
            worker.join()
    if errors:
        raise errors[0]
