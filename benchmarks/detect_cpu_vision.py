"""CPU time of ``detect_parts`` and of the simulated camera per frame, on one core, for the vision results table.

The wall clock of a shared machine counts the time other jobs hold the cores; the CPU time of the
calling thread (``time.thread_time``, OpenCV and numba on one thread) does not. Frames: the
benchmark cell of ``compare_vision.py`` with the noise model (640 x 480 and 1920 x 1080 from
above, 512 x 424 obliquely; red, and red + green + blue), and three touching layouts at
640 x 480 from above (a 5 cm and a 3 cm block side by side: split by height; two 5 cm blocks
offset by a quarter of their common side: cut in two; three in a row: flagged by ``max_size``),
and with the part catalogue (``DetectionParams.part_sizes``: the cell's 5 x 5 x 5, 6 x 4 x 5 and
4 x 4 x 3 cm blocks) the cell frames again and two 5 cm cubes side by side (split by the catalogue).
Then the rendering of the cell (``SimScene.render``, oblique view) at 512 x 424 and 640 x 480,
exact and with the noise model: the process CPU time (``time.process_time``, numba on one
thread, then on all cores) next to the wall clock of the same runs.

Run:  python benchmarks/detect_cpu_vision.py [--repeat 100] [--only detect|render]
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from pathlib import Path

import cv2
import numba
import numpy as np

from robokit.vision.camera import PinholeCamera
from robokit.vision.detection import DetectionParams, detect_parts
from robokit_world.camera_sim import NoiseModel, SimScene

_spec = importlib.util.spec_from_file_location("compare_vision", Path(__file__).with_name("compare_vision.py"))
cv = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cv)

TOUCHING = {
    "5 cm + 3 cm side by side": [((1.0, 0.0), 0.05), ((1.05, 0.0), 0.03)],
    "quarter-offset pair": [((1.0, 0.0), 0.05), ((1.05, 0.0125), 0.05)],
    "three in a row": [((1.0, 0.0), 0.05), ((1.05, 0.0), 0.05), ((1.1, 0.0), 0.05)],
}
CATALOGUE = DetectionParams(part_sizes=[(0.05, 0.05, 0.05), (0.06, 0.04, 0.05), (0.04, 0.04, 0.03)])


def cpu_ms(f, repeat):
    """Median and minimum CPU time (ms) of the calling thread over ``repeat`` calls (after one warm-up)."""
    f()
    ts = []
    for _ in range(repeat):
        t = time.thread_time()
        f()
        ts.append(time.thread_time() - t)
    return 1e3 * float(np.median(ts)), 1e3 * float(np.min(ts))


def touching_scene(blocks):
    s = SimScene()
    s.add_floor()
    s.add_table("table", cv.TABLE, cv.TABLE_XY)
    for i, ((x, y), h) in enumerate(blocks):
        T = np.eye(4)
        T[:3, 3] = [x, y, cv.TABLE[2] + h / 2]
        s.add_box(f"b{i}", (0.05, 0.05, h), T, "red")
    return s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=100)
    ap.add_argument("--only", choices=("detect", "render"), default=None)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    scene, _ = cv.cell_scene()
    if args.only != "detect":
        render_times(scene, args.repeat, threads)
    if args.only == "render":
        return
    frames = [(PinholeCamera.kinect_v1(), cv.T_TOP, "640 x 480 from above"),
              (PinholeCamera.kinect_v2_depth(), cv.T_WORLD_CAMERA, "512 x 424 oblique"),
              (PinholeCamera.kinect_v2_color(), cv.T_TOP, "1920 x 1080 from above")]
    print("| frame | colours | CPU median (min), ms | frames/s |\n|---|---|---|---|")
    for cam, T, name in frames:
        bgr, depth = scene.render(cam, T, noise=NoiseModel(), seed=0)
        for params, label in ((None, ""), (CATALOGUE, ", catalogue")):
            for colors in (("red",), ("red", "green", "blue")):
                n = args.repeat if cam.width < 1000 else max(5, args.repeat // 5)
                med, mn = cpu_ms(lambda: detect_parts(bgr, depth, cam, T, colors, params), n)
                print(f"| {name}{label} | {' + '.join(colors)} | {med:.2f} ({mn:.2f}) | {1000 / med:.0f} |")
    cam = PinholeCamera.kinect_v1()
    layouts = [(name, blocks, None) for name, blocks in TOUCHING.items()]
    layouts.append(("two 5 cm cubes side by side, catalogue", [((1.0, 0.0), 0.05), ((1.05, 0.0), 0.05)], CATALOGUE))
    for name, blocks, params in layouts:
        bgr, depth = touching_scene(blocks).render(cam, cv.T_TOP, noise=NoiseModel(), seed=1)
        med, mn = cpu_ms(lambda: detect_parts(bgr, depth, cam, cv.T_TOP, params=params), max(5, args.repeat // 2))
        dets = detect_parts(bgr, depth, cam, cv.T_TOP, params=params)
        flags = ", ".join("merged" if d.merged else "-" for d in dets)
        print(f"| 640 x 480, {name} | red | {med:.2f} ({mn:.2f}) | {len(dets)} detections: {flags} |")


def render_times(scene, repeat, threads) -> None:
    """Process CPU time and wall clock (median, min; ms) of rendering the cell, exact and with noise."""
    print("| render | numba threads | CPU median (min), ms | wall median (min), ms |\n|---|---|---|---|")
    for cam, name in ((PinholeCamera.kinect_v2_depth(), "512 x 424"), (PinholeCamera.kinect_v1(), "640 x 480")):
        for noise in (None, NoiseModel()):
            for n in sorted({1, threads}):
                numba.set_num_threads(n)
                scene.render(cam, cv.T_WORLD_CAMERA, noise=noise, seed=0)
                cpu, wall = [], []
                for _ in range(repeat):
                    t, w = time.process_time(), time.perf_counter()
                    scene.render(cam, cv.T_WORLD_CAMERA, noise=noise, seed=0)
                    cpu.append(time.process_time() - t)
                    wall.append(time.perf_counter() - w)
                label = f"{name}, {'noise model' if noise else 'exact'}"
                print(f"| {label} | {n} | {1e3 * np.median(cpu):.2f} ({1e3 * np.min(cpu):.2f}) | "
                      f"{1e3 * np.median(wall):.2f} ({1e3 * np.min(wall):.2f}) |")
    numba.set_num_threads(1)


if __name__ == "__main__":
    main()
