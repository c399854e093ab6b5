"""Writing simulated frames to disk, and overlays a person can look at.

Files follow the Kinect/TUM convention that Open3D and OpenCV read directly:
``rgb.png`` (8-bit sRGB), ``depth.png`` (16-bit millimetres, 0 = no reading),
``mask.png`` (16-bit instance ids), ``truth.json`` (sorted keys, rounded floats,
so equal frames give equal bytes). Files are written to a temporary name and
renamed (:func:`pointcog.files.atomic_write`), so a crash or a full disk never leaves half a file
under the real name, and a frame's files are renamed together once all are written.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pointcog.files import atomic_write, atomic_write_all, output_folder
from pointcog.types import INSTANCE_IDS, GroundTruth, Intrinsics

MAX_DEPTH_MM = 65535


def depth_to_mm(depth: np.ndarray) -> np.ndarray:
    """Metric float depth to 16-bit millimetres (0 stays 0, NaN -> 0)."""
    d = np.nan_to_num(np.asarray(depth, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(np.rint(d * 1000.0), 0, MAX_DEPTH_MM).astype(np.uint16)


def depth_from_mm(depth_mm: np.ndarray) -> np.ndarray:
    return np.asarray(depth_mm, dtype=np.float32) / np.float32(1000.0)


def png_bytes(path: str | Path, image: np.ndarray) -> bytes:
    """``image`` encoded as PNG; (H,W,3) arrays are taken as RGB. ``path`` names it in the error."""
    image = np.asarray(image)
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise OSError(f"could not encode {path} as PNG")
    return buf.tobytes()


def json_bytes(data: Any) -> bytes:
    """Sorted keys, one space of indent, a final newline: equal data give equal bytes."""
    return (json.dumps(data, sort_keys=True, indent=1) + "\n").encode()


def write_png(path: str | Path, image: np.ndarray) -> None:
    """PNG written atomically; (H,W,3) arrays are taken as RGB."""
    atomic_write(Path(path), png_bytes(path, image))


def write_json(path: str | Path, data: Any) -> None:
    atomic_write(Path(path), json_bytes(data))


def overlay(rgb: np.ndarray, truth: GroundTruth, mask: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """The frame with boxes, the ground-truth ray and the target's outline drawn in (RGB)."""
    img = np.ascontiguousarray(rgb.copy())
    if truth.target_id is not None:
        target = truth.object(truth.target_id)
        contours, _ = cv2.findContours((mask == target.instance_id).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(img, contours, -1, (255, 220, 0), 2)
    boxes = [(truth.human_box, (60, 120, 255), "human"), (truth.hand_box, (0, 230, 0), "hand")]
    boxes += [(b.human_box, (150, 150, 210), f"bystander {b.index}") for b in truth.bystanders]
    for box, color, label in boxes:
        if box is not None:
            x0, y0, x1, y1 = (int(round(v)) for v in box)
            cv2.rectangle(img, (x0, y0), (x1 - 1, y1 - 1), color, 2)
            cv2.putText(img, label, (x0, max(y0 - 4, 10)), cv2.FONT_HERSHEY_SIMPLEX, 0.45, color, 1, cv2.LINE_AA)
    if truth.ray_world is not None:
        pts = ray_polyline(truth, intrinsics)
        if len(pts) >= 2:
            cv2.polylines(img, [pts], False, (255, 40, 40), 2, cv2.LINE_AA)
    text = f"{truth.gesture}  hand {truth.hand_distance:.2f} m ({truth.band or 'out of bands'})  target {truth.target_id}"
    cv2.putText(img, text, (8, img.shape[0] - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 2, cv2.LINE_AA)
    cv2.putText(img, text, (8, img.shape[0] - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    return img


def ray_polyline(truth: GroundTruth, intrinsics: Intrinsics, max_length: float = 8.0) -> np.ndarray:
    """Pixel polyline of the pointing ray from the fingertip to where it meets the floor."""
    ray = truth.ray_world
    assert ray is not None
    length = max_length
    if ray.direction[2] < -1e-6:
        length = min(length, -ray.origin[2] / ray.direction[2])
    s = np.linspace(0.0, length, 64)
    world = ray.origin + s[:, None] * ray.direction
    T_cw = np.linalg.inv(truth.T_world_camera)
    cam = world @ T_cw[:3, :3].T + T_cw[:3, 3]
    cam = cam[cam[:, 2] > 0.05]
    if len(cam) == 0:
        return np.zeros((0, 1, 2), dtype=np.int32)
    uv = intrinsics.project(cam)
    return np.round(uv).astype(np.int32).reshape(-1, 1, 2)


def write_frame(out_dir: str | Path, sim_frame: Any, with_overlay: bool = True) -> dict[str, Path]:
    """Write one SimFrame's files into ``out_dir`` (made if missing); returns their paths.

    The files are renamed into place together once all are written (:func:`atomic_write_all`): a full disk
    leaves the folder's earlier frame whole, not a new rgb.png beside an old truth.json. Raises OSError
    naming the folder or file that cannot be written."""
    out = output_folder(out_dir)
    f = sim_frame.frame
    truth = sim_frame.truth.to_dict()
    truth["intrinsics"] = f.intrinsics.to_dict()
    truth["T_world_camera_odometry"] = np.round(f.T_world_camera, 6).tolist()
    images = {"rgb": f.rgb, "depth": depth_to_mm(f.depth), "mask": sim_frame.mask.astype(np.uint16)}
    if with_overlay:
        images["overlay"] = overlay(f.rgb, sim_frame.truth, sim_frame.mask, f.intrinsics)
    paths = {name: out / f"{name}.png" for name in images}
    data = {paths[name]: png_bytes(paths[name], image) for name, image in images.items()}
    paths["truth"] = out / "truth.json"
    data[paths["truth"]] = json_bytes(truth)
    atomic_write_all(data)
    return {name: paths[name] for name in ("rgb", "depth", "mask", "truth", "overlay") if name in paths}


__all__ = [
    "INSTANCE_IDS",
    "atomic_write",
    "depth_from_mm",
    "depth_to_mm",
    "json_bytes",
    "overlay",
    "png_bytes",
    "write_frame",
    "write_json",
    "write_png",
]
