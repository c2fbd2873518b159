"""Accuracy studies of ``detect_parts`` on random rendered scenes, with and without a part catalogue.

Three studies, each image rendered exactly and with the noise model (red parts asked; 1 m range;
Kinect v1 640 x 480 and Kinect v2 depth 512 x 424 alternately; random azimuth):

- ``pairs``: 60 layouts of two red blocks of random size 3 to 6 cm and a common random yaw,
  touching along a side with a random offset of up to 40 % of the side, half of them of equal
  height; camera elevation 40 to 89 deg. An image is *silently wrong* when an unflagged
  detection is more than 2 mm (5 mm with noise) off its part or the parts are neither all found
  nor flagged; *split* when both parts are found, one detection each, within that bound; else
  *flagged*. The catalogue is the two blocks' sizes.
- ``same``: 60 layouts as above but of two blocks of one size (the cell's parts come in a few
  kinds), touching along a side with an offset of up to 5 mm; the catalogue is that one size.
- ``scenes``: 40 scenes of six parts (boxes of random size 3 to 6 cm and yaw, or a cylinder, four
  of them red/green/blue, none touching), elevation 35 to 89 deg, cast shadows with the noise;
  every asked part must be found once, unflagged; the catalogue is the six parts' sizes (random
  sizes 3 to 6 cm: entries often lie within the size tolerance of each other, so a detection may
  name a neighbouring entry; that is counted, not a failure).

Run from the checkout (it uses the test scenes in ``tests/vision/conftest.py``)::

    python benchmarks/study_touching_vision.py              # with and without the catalogue

It also writes ``benchmarks/results/vision_touching.png``: two 5 cm cubes touching along a whole
side and three in a row, Kinect v2 depth camera obliquely at 1 m, noise on, detected with the
catalogue (left: without it, one detection each; right: split, flagged M).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "vision"))

import conftest as cf  # the rendered test scenes (after the path)

from robokit.vision.camera import PinholeCamera, look_at
from robokit.vision.detection import DetectionParams, detect_parts


def _view(rng, trial, el_range):
    az = rng.uniform(-np.pi, np.pi)
    el = np.radians(rng.uniform(*el_range))
    target = np.array([1.0, 0.0, 0.75])
    eye = target + np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    T = look_at(eye, target, up=(1.0, 0.0, 0.0) if el > np.radians(80) else (0.0, 0.0, 1.0))
    cam = PinholeCamera.kinect_v1() if trial % 2 else PinholeCamera.kinect_v2_depth()
    return cam, T


def _nearest(det, truth):
    n = min(truth, key=lambda k: np.linalg.norm(det.position_world - truth[k][1]))
    return n, float(np.linalg.norm(det.position_world - truth[n][1]))


def pairs_study(same_size: bool, use_catalogue: bool, n: int = 60) -> dict:
    rng = np.random.default_rng(1 if not same_size else 7)
    stats = {"split": 0, "flagged": 0, "silently_wrong": 0}
    worst_split = 0.0
    silent = []
    for trial in range(n):
        cell = cf.make_cell()
        yaw = rng.uniform(-np.pi, np.pi)
        la, wa, ha = rng.uniform(0.03, 0.06), rng.uniform(0.03, 0.06), rng.uniform(0.03, 0.06)
        if same_size:
            lb, wb, hb = la, wa, ha
            off = rng.uniform(-0.005, 0.005)
        else:
            lb, wb = rng.uniform(0.03, 0.06), rng.uniform(0.03, 0.06)
            hb = ha if rng.uniform() < 0.5 else rng.uniform(0.03, 0.06)
            off = rng.uniform(-0.5, 0.5) * (wa + wb) / 2 * 0.8
        c, s = np.cos(yaw), np.sin(yaw)
        pa = np.array([1.0, 0.0])
        pb = pa + (la / 2 + lb / 2) * np.array([c, s]) + off * np.array([-s, c])
        cell.add_block("a", tuple(pa), yaw, "red", size=(la, wa, ha))
        cell.add_block("b", tuple(pb), yaw, "red", size=(lb, wb, hb))
        cam, T = _view(rng, trial, (40, 89))
        params = DetectionParams(part_sizes=[(la, wa, ha), (lb, wb, hb)]) if use_catalogue else None
        for noisy in (False, True):
            bgr, depth = cell.scene.render(cam, T, noise=cf.camera_sim.NoiseModel() if noisy else None, seed=trial)
            dets = detect_parts(bgr, depth, cam, T, params=params)
            bound = 0.005 if noisy else 0.002
            matched = [_nearest(d, cell.truth) for d in dets]
            names = sorted(m[0] for m in matched)
            wrong = any(not d.merged and e > bound for d, (_, e) in zip(dets, matched))
            if wrong or (not any(d.merged for d in dets) and names != ["a", "b"]):
                stats["silently_wrong"] += 1
                silent.append((trial, noisy, round(abs(ha - hb) * 1000, 1), round(off * 1000, 1),
                               [(round(d.size[0] * 1000), d.merged) for d in dets]))
            elif names == ["a", "b"] and all(e <= bound for _, e in matched):
                stats["split"] += 1
                worst_split = max(worst_split, max(e for _, e in matched))
            else:
                stats["flagged"] += 1
    stats["worst_split_mm"] = round(worst_split * 1000, 2)
    stats["silent_cases"] = silent
    return stats


def scenes_study(use_catalogue: bool, n: int = 40) -> dict:
    rng = np.random.default_rng(0)
    bad = []
    errs = {False: [], True: []}
    size_err = {False: 0.0, True: 0.0}
    confusions = 0
    colors = ["red", "green", "blue", "red", "yellow", "orange"]
    for trial in range(n):
        cell = cf.make_cell()
        placed, sizes = [], []
        for i, col in enumerate(colors):
            for _ in range(100):
                xy = rng.uniform([0.75, -0.2], [1.25, 0.2])
                if all(np.linalg.norm(xy - p) > 0.11 for p in placed):
                    break
            placed.append(xy)
            size = tuple(rng.uniform(0.03, 0.06, 3))
            if i == 3 and trial % 2:
                cell.add_round(f"p{i}", tuple(xy), col)
                sizes.append((0.05, 0.05, 0.05))
            else:
                cell.add_block(f"p{i}", tuple(xy), rng.uniform(-np.pi, np.pi), col, size=size)
                sizes.append(size)
        cam, T = _view(rng, trial, (35, 89))
        params = DetectionParams(part_sizes=sizes) if use_catalogue else None
        for noisy in (False, True):
            bgr, depth = cell.scene.render(cam, T, noise=cf.camera_sim.NoiseModel() if noisy else None,
                                           seed=trial, shadows=noisy)
            dets = detect_parts(bgr, depth, cam, T, colors=("red", "green", "blue"), params=params)
            wanted = sorted(k for k, v in cell.truth.items() if v[0] in ("red", "green", "blue"))
            got = []
            for d in dets:
                name, e = _nearest(d, cell.truth)
                got.append(name)
                errs[noisy].append(e)
                true = cell.truth[name][3]
                size_err[noisy] = max(size_err[noisy], abs(d.size[0] - max(true[:2])), abs(d.size[1] - min(true[:2])),
                                      abs(d.size[2] - true[2]))
                if d.merged or d.touches_border or d.depth_missing:
                    bad.append((trial, noisy, name, "flagged", d.size.round(4).tolist()))
                if use_catalogue and d.part_index >= 0 and sizes[d.part_index] != sizes[int(name[1:])]:
                    confusions += 1  # another entry within the tolerance matched better (not a wrong detection)
            if got != wanted and sorted(got) != wanted:
                bad.append((trial, noisy, "got", sorted(got), "wanted", wanted))
    return {"bad": bad, "confusions": confusions,
            "max_mm": [round(1000 * max(errs[k]), 2) for k in (False, True)],
            "median_mm": [round(1000 * float(np.median(errs[k])), 2) for k in (False, True)],
            "max_size_error_mm": [round(1000 * size_err[k], 2) for k in (False, True)]}


def picture(path: Path) -> None:
    """Without and with the catalogue, side by side, as a PNG."""
    import cv2

    from robokit_world.camera_sim import draw_detections

    cell = cf.make_cell()
    yaw = np.radians(20.0)
    for i in range(2):
        cell.add_block(f"pair{i}", (0.95 + 0.05 * i * np.cos(yaw), 0.08 + 0.05 * i * np.sin(yaw)), yaw, "red")
    for i in range(3):
        cell.add_block(f"row{i}", (1.05 + 0.05 * i, -0.1), 0.0, "green")
    cam, T = cf.VIEWS["oblique_kinect_v2"]
    bgr, depth = cell.scene.render(cam, T, noise=cf.camera_sim.NoiseModel(), seed=3)
    images = []
    for params in (None, DetectionParams(part_sizes=[(0.05, 0.05, 0.05)])):
        dets = detect_parts(bgr, depth, cam, T, colors=("red", "green"), params=params)
        images.append(draw_detections(bgr, dets, None, cam, T)[250:650, 200:900])
    path.parent.mkdir(parents=True, exist_ok=True)
    from robokit._io import atomic_path

    with atomic_path(path) as tmp:
        cv2.imwrite(str(tmp), np.hstack(images))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", choices=("pairs", "same", "scenes", "all"), default="all")
    ap.add_argument("--png", type=Path, default=Path(__file__).parent / "results" / "vision_touching.png")
    args = ap.parse_args(argv)
    picture(args.png)
    for cat in (False, True):
        label = "with the catalogue" if cat else "without a catalogue"
        if args.study in ("pairs", "all"):
            st = pairs_study(False, cat)
            print(f"pairs, {label}: split {st['split']}, flagged {st['flagged']}, silently wrong "
                  f"{st['silently_wrong']} of 120 (worst split error {st['worst_split_mm']} mm)")
            for case in st["silent_cases"]:
                print("   silently wrong: trial, noisy, height difference mm, offset mm, [(length mm, merged)]:", case)
        if args.study in ("same", "all"):
            st = pairs_study(True, cat)
            print(f"same-size pairs, {label}: split {st['split']}, flagged {st['flagged']}, silently wrong "
                  f"{st['silently_wrong']} of 120 (worst split error {st['worst_split_mm']} mm)")
            for case in st["silent_cases"]:
                print("   silently wrong: trial, noisy, height difference mm, offset mm, [(length mm, merged)]:", case)
        if args.study in ("scenes", "all"):
            st = scenes_study(cat)
            print(f"scenes, {label}: {len(st['bad'])} images with a problem; position error max {st['max_mm']} mm, "
                  f"median {st['median_mm']} mm (exact, noise); size error max {[float(v) for v in st['max_size_error_mm']]} mm; "
                  f"{st['confusions']} detections matched another catalogue entry than their part's")
            for b in st["bad"]:
                print("   ", b)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
