"""A compiled loop run in a thread beside Open3D's index build (the bake's ``_Prefetch``, for the renderer).

Open3D builds Embree's index on the first ray cast, on one core, holding the
GIL (~0.5 s for 1.5M triangles): what a render needs before any ray -- the
meshes' vertex normals (``_shading.MeshPreparation``), the image buffers' fills
(``render``) -- runs meanwhile on the other core in kernels that hold no GIL.
"""

from __future__ import annotations

import threading
import time

import numpy as np

__all__ = ["KernelThread"]


class KernelThread(threading.Thread):
    """``kernel(started, *args)`` in a thread; ``kernel`` sets ``started[0]`` once it holds no GIL.

    :meth:`start_and_wait` returns once the kernel runs (before that the thread
    still needs the GIL, which Open3D's build would not give it);
    :meth:`result` waits for it and re-raises what it raised. Without a start,
    :meth:`result` runs it in the caller's thread.
    """

    def __init__(self, kernel, *args, name: str = "reliefkit-render-kernel") -> None:
        super().__init__(name=name, daemon=True)
        self.kernel, self.args = kernel, args
        self.started = np.zeros(1, np.uint8)
        self.value = None
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            self.value = self.kernel(self.started, *self.args)
        except BaseException as exc:  # re-raised in the caller's thread by result()
            self.error = exc

    def start_and_wait(self) -> "KernelThread":
        self.start()
        while not self.started[0] and self.is_alive():
            time.sleep(1e-4)  # gives the thread the GIL it needs to enter the kernel
        return self

    def result(self):
        if self.ident is None:
            self.run()
        else:
            self.join()
        if self.error is not None:
            raise self.error
        return self.value
