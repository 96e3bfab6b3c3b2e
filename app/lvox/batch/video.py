"""A turntable's frames as an MP4 (H.264) through PyAV, written atomically next to the frames."""

from __future__ import annotations

import os
from pathlib import Path

from lvox.errors import LvoxError

#: What installs the video writer.
VIDEO_HINT = "pip install av (or pip install 'lvox[batch]')"


def write_video(frames: list[Path], path: str | os.PathLike, fps: int = 24) -> Path:
    """Encodes PNG ``frames`` (all one size) as H.264 in an MP4 at ``path``; returns it.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> from lvox.io.image import write_image
    >>> with tempfile.TemporaryDirectory() as d:
    ...     frames = [pathlib.Path(d, f"{k}.png") for k in range(3)]
    ...     for k, f in enumerate(frames):
    ...         _ = write_image(f, np.full((16, 16, 3), k / 3, np.float32))
    ...     write_video(frames, pathlib.Path(d, "t.mp4")).stat().st_size > 0
    True
    """
    try:
        import av
    except ImportError:
        raise LvoxError(f"{path}: writing the turntable's video needs PyAV ({VIDEO_HINT})") from None
    from lvox.atomic import atomic_destination
    from lvox.io.image import read_image

    path = Path(path)
    with atomic_destination(path) as tmp:
        with av.open(str(tmp), mode="w", format="mp4") as container:
            stream = None
            for frame_path in frames:
                rgb = read_image(frame_path)[0]
                if rgb.dtype != "uint8":
                    rgb = (rgb.clip(0, 1) * 255 + 0.5).astype("uint8")
                rgb = rgb[..., :3]
                if stream is None:
                    h, w = rgb.shape[:2]
                    stream = container.add_stream("libx264", rate=fps)
                    # H.264 in yuv420p needs even sizes: a frame of odd size is padded by one pixel.
                    stream.width, stream.height = w + (w % 2), h + (h % 2)
                    stream.pix_fmt = "yuv420p"
                    stream.options = {"crf": "18"}
                if rgb.shape[0] % 2 or rgb.shape[1] % 2:
                    import numpy as np

                    rgb = np.pad(rgb, ((0, rgb.shape[0] % 2), (0, rgb.shape[1] % 2), (0, 0)), mode="edge")
                for packet in stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")):
                    container.mux(packet)
            if stream is not None:
                for packet in stream.encode():
                    container.mux(packet)
    return path
