"""Reading a scan, mesh or scene on a background thread (big scans take seconds), polled by the GUI,
which then hands the result to the session on its own thread."""

from __future__ import annotations

import threading
import time

from lvox.errors import LvoxError


class LoadTask:
    """Runs :func:`lvox.model.session.read_data` on a thread started at once. ``status`` is
    ``running``, ``done`` (``scene`` and ``volume`` are set) or ``failed`` (``error`` says why).

    Examples
    --------
    >>> t = LoadTask("no/such/scan.nrrd"); t.wait(10)
    True
    >>> t.status, t.error
    ('failed', 'no/such/scan.nrrd: no such file or folder')
    """

    def __init__(self, path, **options) -> None:
        self.path, self.options = path, options
        self.status = "running"
        self.scene = self.volume = None
        self.error: str | None = None
        self.error_path = None  # the file the error is about (a broken slice), when it names one
        self.started = time.monotonic()
        self.seconds: float | None = None
        self._thread = threading.Thread(target=self._run, name="lvox-load", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        from lvox.model.session import read_data

        try:
            self.scene, self.volume = read_data(self.path, **self.options)
            self.status = "done"
        except (LvoxError, OSError, ValueError) as e:
            self.error, self.status = str(e), "failed"
            self.error_path = getattr(e, "path", None)
        except Exception as e:  # noqa: BLE001 - shown to the user; the app must survive it
            self.error, self.status = f"{type(e).__name__}: {e}", "failed"
        self.seconds = time.monotonic() - self.started

    def wait(self, timeout: float | None = None) -> bool:
        """Waits for the thread; True when it has finished.

        Examples
        --------
        >>> LoadTask.wait  # doctest: +ELLIPSIS
        <function LoadTask.wait at ...>
        """
        self._thread.join(timeout)
        return not self._thread.is_alive()
