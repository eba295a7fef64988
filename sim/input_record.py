"""The simulator's raw inputs into its rerun stream, for ``shared-attention play`` (runtime/playback.py).

``inputs/<port>`` gets the encoded payload (the very bytes that were published, header included)
and its ``stamp_ns`` / ``sent_ns`` as int64 columns (exact, whatever the viewer shows);
a stereo pair also goes to ``inputs/stereo/left|right`` as JPEG images for the viewer.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import rerun as rr

from interfaces.codec import encode
from runtime.rerun_blueprint import set_time_ns


def log_input(stream: rr.RecordingStream, port: str, msg) -> None:
    set_time_ns(stream, msg.stamp_ns)
    stream.log(f"inputs/{port}", rr.AnyValues(payload=pa.array([encode(msg)], pa.binary()),
                                              stamp_ns=[msg.stamp_ns], sent_ns=[msg.sent_ns]))
    if port == "stereo":
        for side, img in (("left", msg.left), ("right", msg.right)):
            channels = 3 if img.encoding == "rgb8" else 1
            pixels = np.frombuffer(img.data, np.uint8).reshape(img.height, img.width, channels)
            stream.log(f"inputs/stereo/{side}",
                       rr.Image(pixels, color_model="RGB" if channels == 3 else "L").compress(jpeg_quality=75))
