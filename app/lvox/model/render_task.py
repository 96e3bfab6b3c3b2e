"""A render running on a background thread, polled by the GUI: a coarse image first (a quarter of the
size, direct light only, in well under a second), then the full render with the image after each of
its progressive passes, progress, ETA and cancel. Nothing here calls back into the caller's thread; the GUI reads the state on a timer."""

from __future__ import annotations

import threading
import time

import numpy as np

from lvox.errors import LvoxError, RenderCancelled


class RenderTask:
    """Renders ``scene`` with ``integrator`` and ``settings`` on a thread started at once.

    ``status`` is ``running``, ``done``, ``cancelled`` or ``failed``; ``stage`` is ``coarse`` then
    ``final``; ``image`` is the latest image (the coarse one until the final one is done).

    Examples
    --------
    >>> from lvox.scene import Scene
    >>> s = Scene.from_dict({"lvox_scene": 1, "film": {"width": 8, "height": 6},
    ...                      "camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]}})
    >>> t = RenderTask(s, "direct", {"spp": 1}); t.wait(30)
    True
    >>> t.status, t.image.shape
    ('done', (6, 8, 3))
    """

    def __init__(self, scene, integrator: str, settings: dict, *, coarse: bool = True, threads: int | None = None):
        self.scene, self.integrator, self.settings = scene, integrator, dict(settings)
        self.status, self.stage = "running", "coarse" if coarse else "final"
        self.fraction = 0.0
        self.image: np.ndarray | None = None
        self.result = None
        self.error: str | None = None
        self.started = time.monotonic()
        self.first_image_seconds: float | None = None
        self.passes = 0  # progressive passes in ``image`` (for mc, pcb and pcbex)
        self.denoise_seconds = 0.0  # what denoising the image shown took (0 without denoise)
        self._stage_started = self.started
        self._cancel = threading.Event()
        self._threads = threads
        self._thread = threading.Thread(target=self._run, args=(coarse,), name="lvox-render", daemon=True)
        self._thread.start()

    # ----------------------------------------------------------------------------- the thread

    def _progress(self, fraction: float) -> bool:
        self.fraction = float(fraction)
        return not self._cancel.is_set()

    def _run(self, coarse: bool) -> None:
        import lvox

        try:
            if coarse:
                w = max(1, self.scene.film.width // 4)
                h = max(1, self.scene.film.height // 4)
                # Denoised like the render it stands in for, so the first image is clean too.
                denoise = {k: v for k, v in self.settings.items() if k in ("denoise", "denoise_guides")}
                r = lvox.render(self.scene, "direct", width=w, height=h, spp=1,
                                threads=self._threads, cancel=self._cancel, **denoise)
                self.denoise_seconds = r.stats["phase_seconds"].get("denoise", 0.0)
                # Nearest-neighbour upscale to the final size, so the view does not jump.
                ys = np.minimum(np.arange(self.scene.film.height) * h // self.scene.film.height, h - 1)
                xs = np.minimum(np.arange(self.scene.film.width) * w // self.scene.film.width, w - 1)
                self.image = r.image[ys][:, xs]
                self.first_image_seconds = time.monotonic() - self.started
                self.stage, self.fraction, self._stage_started = "final", 0.0, time.monotonic()
            preview = None if self.integrator == "direct" else self._preview  # direct has one pass
            self.result = lvox.render(self.scene, self.integrator, progress=self._progress, cancel=self._cancel,
                                      threads=self._threads, preview=preview, **self.settings)
            self.image = self.result.image
            self.denoise_seconds = self.result.stats["phase_seconds"].get("denoise", 0.0)
            if self.first_image_seconds is None:
                self.first_image_seconds = time.monotonic() - self.started
            self.fraction, self.status = 1.0, "done"
        except RenderCancelled:
            self.status = "cancelled"
        except LvoxError as e:
            self.error, self.status = str(e), "failed"
        except Exception as e:  # noqa: BLE001 - shown to the user; the app must survive it
            self.error, self.status = f"{type(e).__name__}: {e}", "failed"

    def _preview(self, image: np.ndarray, passes: int, info: dict) -> None:
        self.image, self.passes, self.denoise_seconds = image, passes, info["denoise_seconds"]
        if self.first_image_seconds is None:
            self.first_image_seconds = time.monotonic() - self.started

    # ----------------------------------------------------------------------------- the caller

    def cancel(self) -> None:
        """Asks the render to stop; it does within a few milliseconds (``status`` becomes ``cancelled``).

        Examples
        --------
        >>> RenderTask.cancel  # doctest: +ELLIPSIS
        <function RenderTask.cancel at ...>
        """
        self._cancel.set()

    def wait(self, timeout: float | None = None) -> bool:
        """Waits for the thread; True when it has finished.

        Examples
        --------
        >>> RenderTask.wait  # doctest: +ELLIPSIS
        <function RenderTask.wait at ...>
        """
        self._thread.join(timeout)
        return not self._thread.is_alive()

    @property
    def eta_seconds(self) -> float | None:
        """Seconds left in the current stage, from its progress so far (None before any).

        Examples
        --------
        >>> RenderTask.eta_seconds.__doc__.split()[0]
        'Seconds'
        """
        if self.status != "running" or self.fraction <= 0.01:
            return None
        spent = time.monotonic() - self._stage_started
        return spent * (1.0 - self.fraction) / self.fraction
