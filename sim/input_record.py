"""The simulator's raw inputs into its rerun stream, for ``shared-attention play`` (runtime/playback.py).

``inputs/<port>`` gets the encoded payload (the very bytes that were published, header included)
compressed losslessly (``payload_zstd``: zstd of the rows' differences, ``payload_stride`` the
row length, ``payload_bytes`` the size before; runtime/recording.py ``compress_payload``), and its
``stamp_ns`` / ``sent_ns`` as int64 columns (exact, whatever the viewer shows). A
stereo pair also goes to ``inputs/stereo/left|right`` as JPEG images for the viewer, at the
recording's image rate (runtime/recording.py ``ImageRate``).
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import rerun as rr
from shared_attention.interfaces.codec import encode
from shared_attention.runtime.recording import ImageRate, compress_payload
from shared_attention.runtime.rerun_blueprint import set_time_ns


def log_input(stream: rr.RecordingStream, port: str, msg, images: ImageRate | None = None) -> None:
    set_time_ns(stream, msg.stamp_ns)
    data = encode(msg)
    stride = msg.left.width * (3 if msg.left.encoding == "rgb8" else 1) if port == "stereo" else 0
    stream.log(
        f"inputs/{port}",
        rr.AnyValues(
            payload_zstd=pa.array([compress_payload(data, stride)], pa.binary()),
            payload_bytes=[len(data)],
            payload_stride=[stride],
            stamp_ns=[msg.stamp_ns],
            sent_ns=[msg.sent_ns],
        ),
    )
    if port == "stereo" and images is not None:
        for side, img in (("left", msg.left), ("right", msg.right)):
            if not images.due(side, msg.stamp_ns):
                continue
            channels = 3 if img.encoding == "rgb8" else 1
            pixels = np.frombuffer(img.data, np.uint8).reshape(img.height, img.width, channels)
            stream.log(
                f"inputs/stereo/{side}",
                rr.Image(pixels, color_model="RGB" if channels == 3 else "L").compress(jpeg_quality=75),
            )
