"""Tests of chessboard pose estimation and hand-eye calibration on rendered images."""

from __future__ import annotations

import numpy as np
import pytest

from robokit.errors import InputError, LimitError, NotOrthonormalError, ShapeError, UnknownNameError
from robokit.spatial import invert_transform, matrix_from_rpy, pose_error, rot_z
from robokit.vision.calibration import (
    HAND_EYE_METHODS,
    CharucoBoard,
    calibrate_hand_eye,
    detect_charuco,
    detect_chessboard,
)
from robokit.vision.camera import PinholeCamera, look_at


def pose(rpy, t):
    T = np.eye(4)
    T[:3, :3] = matrix_from_rpy(rpy)
    T[:3, 3] = t
    return T


CAM = PinholeCamera.kinect_v1()
T_WORLD_CAMERA = look_at([0.4, 0.0, 1.6], [1.0, 0.0, 0.75])  # the cell camera (eye-to-hand)
T_WORLD_BASE = pose([0.0, 0.0, 0.5], [1.0, -0.7, 0.0])  # the arm's base in the world
T_GRIPPER_BOARD = pose([0.0, 0.0, 0.4], [0.01, 0.02, 0.03])  # unknown to the calibration
T_GRIPPER_CAMERA = pose([0.0, 0.2, np.pi / 2], [0.05, 0.0, 0.04])  # eye-in-hand, unknown


CHARUCO = CharucoBoard((9, 6), 0.035, 0.027)  # about the chessboard's size; markers of 2.6 px per bit at 1 m


def board_scene(sim, kind="chessboard"):
    scene = sim.SimScene(background="gray")
    if kind == "chessboard":
        scene.add_chessboard("board", np.eye(4), squares=(10, 7), square_size=0.03)
    else:
        scene.add_charuco_board("board", np.eye(4), CHARUCO)
    return scene


def board_detector(scene, kind):
    """``detect(bgr) -> BoardObservation | None`` for the scene's board."""
    if kind == "chessboard":
        pattern, corners = scene.chessboard("board")
        return lambda bgr: detect_chessboard(bgr, CAM, pattern, corners)
    board = scene.charuco("board")
    return lambda bgr: detect_charuco(bgr, CAM, board)


def eye_to_hand_views(sim, n=12, seed=1, noise=None, kind="chessboard"):
    """Board on the gripper moved in front of the fixed camera; returns A, B and the truth."""
    scene = board_scene(sim, kind)
    detect = board_detector(scene, kind)
    rng = np.random.default_rng(seed)
    face = look_at([0.95, 0.0, 0.85], T_WORLD_CAMERA[:3, 3])  # board z towards the camera
    A, B = [], []
    for i in range(n):
        T_world_board = face.copy()
        T_world_board[:3, :3] = face[:3, :3] @ matrix_from_rpy(rng.uniform(-0.4, 0.4, 3))
        T_world_board[:3, 3] += rng.uniform(-0.06, 0.06, 3)
        scene.set_pose("board", T_world_board)
        bgr, _ = scene.render(CAM, T_WORLD_CAMERA, noise=noise, seed=seed * 100 + i)
        obs = detect(bgr)
        if obs is None:
            continue
        A.append(invert_transform(T_WORLD_BASE) @ T_world_board @ invert_transform(T_GRIPPER_BOARD))
        B.append(obs.T_camera_board)
    return np.array(A), np.array(B), invert_transform(T_WORLD_BASE) @ T_WORLD_CAMERA


def eye_in_hand_views(sim, n=12, seed=2, noise=None, kind="chessboard"):
    """Camera on the gripper looking at a board lying on the table."""
    scene = board_scene(sim, kind)
    T_world_board = pose([0.0, 0.0, 0.3], [1.0, 0.0, 0.76])
    scene.set_pose("board", T_world_board)
    detect = board_detector(scene, kind)
    rng = np.random.default_rng(seed)
    A, B = [], []
    for i in range(n):
        az, el = rng.uniform(-np.pi, np.pi), rng.uniform(np.radians(50), np.radians(80))
        dist = rng.uniform(0.55, 0.75)
        eye = T_world_board[:3, 3] + dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        T_world_camera = look_at(eye, T_world_board[:3, 3] + rng.uniform(-0.03, 0.03, 3))
        T_world_camera[:3, :3] = T_world_camera[:3, :3] @ rot_z(rng.uniform(-0.5, 0.5))
        bgr, _ = scene.render(CAM, T_world_camera, noise=noise, seed=seed * 100 + i)
        obs = detect(bgr)
        if obs is None:
            continue
        A.append(invert_transform(T_WORLD_BASE) @ T_world_camera @ invert_transform(T_GRIPPER_CAMERA))
        B.append(obs.T_camera_board)
    return np.array(A), np.array(B), T_GRIPPER_CAMERA


def test_board_pose_from_a_rendered_image(cells):
    scene = board_scene(cells.sim)
    pattern, corners = scene.chessboard("board")
    T_world_board = look_at([0.95, 0.0, 0.85], T_WORLD_CAMERA[:3, 3])
    # tilted by 20 / 11 deg (a fronto-parallel plane leaves the tilt of a PnP pose poorly determined)
    for turn in (0.0, np.pi / 2, np.pi):  # the corner order must follow the board, not the image
        T = T_world_board @ pose([0.35, 0.2, turn], [0.0, 0.0, 0.0])
        scene.set_pose("board", T)
        bgr, _ = scene.render(CAM, T_WORLD_CAMERA)
        obs = detect_chessboard(bgr, CAM, pattern, corners)
        dt, dr = pose_error(obs.T_camera_board, invert_transform(T_WORLD_CAMERA) @ T)
        assert dt < 0.001 and np.degrees(dr) < 0.2, (turn, dt, np.degrees(dr))
        assert obs.reprojection_rms < 0.2
        # corner 0 is where the board frame says it is
        p0 = (invert_transform(T_WORLD_CAMERA) @ T @ np.append(corners[0], 1.0))[:3]
        assert np.linalg.norm(obs.corners_px[0] - CAM.project(p0)) < 0.5


def test_board_cut_by_the_image_border_is_not_used(cells):
    scene = board_scene(cells.sim)
    pattern, corners = scene.chessboard("board")
    T = look_at([0.95, 0.0, 0.85], T_WORLD_CAMERA[:3, 3])
    T[:3, 3] += [0.0, 0.0, 0.33]  # the top rows of squares leave the image
    scene.set_pose("board", T)
    bgr, _ = scene.render(CAM, T_WORLD_CAMERA)
    obs = detect_chessboard(bgr, CAM, pattern, corners)
    assert obs is None or pose_error(obs.T_camera_board, invert_transform(T_WORLD_CAMERA) @ T)[0] < 0.001
    # nothing in the image at all
    assert detect_chessboard(np.full((480, 640, 3), 128, np.uint8), CAM, pattern, corners) is None


@pytest.mark.parametrize("kind", ["chessboard", "charuco"])
@pytest.mark.parametrize("setup", ["eye_to_hand", "eye_in_hand"])
def test_calibration_recovers_the_camera_pose_without_noise(cells, setup, kind):
    views = eye_to_hand_views if setup == "eye_to_hand" else eye_in_hand_views
    A, B, truth = views(cells.sim, kind=kind)
    assert len(A) >= 10
    res = calibrate_hand_eye(A, B, setup=setup)
    dt, dr = pose_error(res.T, truth)
    assert dt < 0.001, f"{dt * 1000:.3f} mm"
    assert np.degrees(dr) < 0.1, f"{np.degrees(dr):.4f} deg"
    assert res.residual_translation.shape == (len(A),) and res.rms_translation < 0.001
    other = T_GRIPPER_BOARD if setup == "eye_to_hand" else invert_transform(T_WORLD_BASE) @ pose([0, 0, 0.3], [1.0, 0.0, 0.76])
    assert pose_error(res.T_other, other)[0] < 0.002


@pytest.mark.parametrize("kind", ["chessboard", "charuco"])
def test_calibration_error_with_sensor_and_robot_noise(cells, kind):
    """Documents the error with the noise model on and 0.05 mm / 0.005 deg robot pose noise.

    Measured (seed 3, 12 stations, 640 x 480): 0.65 mm and 0.048 deg; asserted loosely.
    """
    A, B, truth = eye_to_hand_views(cells.sim, seed=3, noise=cells.sim.NoiseModel(color_sigma=3.0), kind=kind)
    rng = np.random.default_rng(7)
    A_noisy = np.array([a @ pose(rng.normal(0, np.radians(0.005), 3), rng.normal(0, 0.00005, 3)) for a in A])
    res = calibrate_hand_eye(A_noisy, B)
    dt, dr = pose_error(res.T, truth)
    assert dt < 0.002 and np.degrees(dr) < 0.2, (dt, np.degrees(dr))
    # the residuals reflect the noise: non-zero, but at the level of the errors
    assert 1e-5 < res.rms_translation < 0.002


@pytest.mark.parametrize("method", sorted(HAND_EYE_METHODS))
@pytest.mark.parametrize("setup", ["eye_to_hand", "eye_in_hand"])
def test_every_method_solves_exact_synthetic_data(method, setup):
    rng = np.random.default_rng(5)
    X = pose([2.5, 0.1, 1.6], [1.2, 0.1, 1.5])
    Y = pose([0.1, -0.2, 0.3], [0.02, 0.0, 0.05])
    A = np.array([pose(rng.uniform(-0.6, 0.6, 3), rng.uniform(0.3, 0.8, 3)) for _ in range(10)])
    if setup == "eye_to_hand":  # A Y = X B
        B = invert_transform(X) @ A @ Y
    else:  # A X B = Y
        B = invert_transform(A @ X) @ Y
    for refine in (False, True):
        res = calibrate_hand_eye(A, B, setup=setup, method=method, refine=refine)
        assert pose_error(res.T, X)[0] < 1e-6 and pose_error(res.T, X)[1] < 1e-6
        assert pose_error(res.T_other, Y)[0] < 1e-6
        assert res.rms_translation < 1e-6 and res.rms_rotation < 1e-6


def test_bad_calibration_inputs_raise():
    A = np.array([np.eye(4)] * 4)
    with pytest.raises(InputError, match="at least 3"):
        calibrate_hand_eye(A[:2], A[:2])
    with pytest.raises(ShapeError, match="T_camera_board"):
        calibrate_hand_eye(A, A[:3])
    with pytest.raises(UnknownNameError, match="setup"):
        calibrate_hand_eye(A, A, setup="eye_on_hand")
    with pytest.raises(UnknownNameError, match="method"):
        calibrate_hand_eye(A, A, method="magic")
    bad = A.copy()
    bad[0, 0, 0] = 2.0
    with pytest.raises(NotOrthonormalError, match="T_base_gripper"):
        calibrate_hand_eye(bad, A)
    corners = np.zeros((54, 3))
    img = np.zeros((480, 640), np.uint8)
    with pytest.raises(InputError, match="half turn"):
        detect_chessboard(img, CAM, (8, 6), np.zeros((48, 3)))
    with pytest.raises(ShapeError, match="corners_board"):
        detect_chessboard(img, CAM, (9, 6), np.zeros((50, 3)))
    with pytest.raises(ShapeError, match="image size"):
        detect_chessboard(img[:-1], CAM, (9, 6), corners)
    with pytest.raises(InputError, match="uint8"):
        detect_chessboard(img.astype(float), CAM, (9, 6), corners)
    with pytest.raises(LimitError, match="pattern_size"):
        detect_chessboard(img, CAM, (1, 6), corners)


@pytest.mark.parametrize("method", sorted(HAND_EYE_METHODS))
def test_motions_without_two_rotation_axes_raise(method):
    # pure translations, or turns about one axis only, leave the hand-eye transform undetermined:
    # an error, not a wrong answer with zero residuals
    rng = np.random.default_rng(6)
    X = pose([2.5, 0.1, 1.6], [1.2, 0.1, 1.5])
    Y = pose([0.1, -0.2, 0.3], [0.02, 0.0, 0.05])
    for rpy in (lambda: [0.1, 0.2, 0.3], lambda: [0.1, 0.2, rng.uniform(-1.0, 1.0)]):
        A = np.array([pose(rpy(), rng.uniform(0.3, 0.8, 3)) for _ in range(6)])
        A[:, :3, :3] = A[:, :3, :3] @ matrix_from_rpy([0.3, -0.2, 0.1])  # the common axis is not a base axis
        B = invert_transform(X) @ A @ Y
        with pytest.raises(InputError, match="T_base_gripper"):
            calibrate_hand_eye(A, B, method=method)
    with pytest.raises(InputError, match="pattern_size"):
        detect_chessboard(np.zeros((480, 640), np.uint8), CAM, (9.5, 6), np.zeros((54, 3)))


# ---------------------------------------------------------------------- ChArUco boards
def _charuco_truth_px(T_camera_board, board):
    p = (T_camera_board @ np.c_[board.corners_board(), np.ones(board.n_corners)].T).T[:, :3]
    return CAM.project(p)


def test_charuco_pose_and_corner_ids_from_a_rendered_image(cells):
    scene = board_scene(cells.sim, "charuco")
    T_world_board = look_at([0.95, 0.0, 0.85], T_WORLD_CAMERA[:3, 3])
    for turn in (0.0, np.pi / 2, np.pi):  # ids, not the image order, say which corner is which
        T = T_world_board @ pose([0.35, 0.2, turn], [0.0, 0.0, 0.0])
        scene.set_pose("board", T)
        bgr, _ = scene.render(CAM, T_WORLD_CAMERA)
        obs = detect_charuco(bgr, CAM, CHARUCO)
        T_true = invert_transform(T_WORLD_CAMERA) @ T
        dt, dr = pose_error(obs.T_camera_board, T_true)
        assert dt < 0.001 and np.degrees(dr) < 0.2, (turn, dt, np.degrees(dr))
        # most of the corners (a marker of 2.6 px per bit is sometimes missed, and its corners with it)
        assert len(obs.corner_ids) >= 0.8 * CHARUCO.n_corners and len(set(obs.corner_ids)) == len(obs.corner_ids)
        err = np.linalg.norm(obs.corners_px - _charuco_truth_px(T_true, CHARUCO)[obs.corner_ids], axis=1)
        assert err.max() < 0.2 and obs.reprojection_rms < 0.2


@pytest.mark.parametrize("case", ["occluded", "out_of_view"])
def test_charuco_board_partly_hidden_or_out_of_view_still_gives_its_pose(cells, case):
    scene = board_scene(cells.sim, "charuco")
    T = look_at([0.95, 0.0, 0.85], T_WORLD_CAMERA[:3, 3]) @ pose([0.3, 0.15, 0.2], [0.0, 0.0, 0.0])
    T_box = np.eye(4)
    if case == "occluded":  # a box between the camera and the right part of the board
        T_box[:3, 3] = 0.6 * T_WORLD_CAMERA[:3, 3] + 0.4 * (T @ [-0.09, 0.0, 0.0, 1.0])[:3]
        scene.add_box("occluder", (0.06, 0.06, 0.06), T_box, "dark_gray")
    else:  # the board's right part out of the image
        T[:3, 3] += invert_transform(T_WORLD_CAMERA)[:3, :3].T @ [0.42, 0.0, 0.0]
    scene.set_pose("board", T)
    bgr, _ = scene.render(CAM, T_WORLD_CAMERA)
    obs = detect_charuco(bgr, CAM, CHARUCO)
    assert obs is not None
    assert 6 <= len(obs.corner_ids) < 0.8 * CHARUCO.n_corners  # a part of the corners, each with its id
    T_true = invert_transform(T_WORLD_CAMERA) @ T
    err = np.linalg.norm(obs.corners_px - _charuco_truth_px(T_true, CHARUCO)[obs.corner_ids], axis=1)
    assert err.max() < 0.3
    dt, dr = pose_error(obs.T_camera_board, T_true)
    assert dt < 0.002 and np.degrees(dr) < 0.3, (dt, np.degrees(dr))
    # a chessboard cannot be used when part of it is hidden: its detector gives nothing (or the right pose)
    chess = board_scene(cells.sim)
    chess.set_pose("board", T)
    if case == "occluded":
        chess.add_box("occluder", (0.06, 0.06, 0.06), T_box, "dark_gray")
    img, _ = chess.render(CAM, T_WORLD_CAMERA)
    pattern, corners = chess.chessboard("board")
    assert detect_chessboard(img, CAM, pattern, corners) is None


def test_charuco_with_lens_distortion(cells):
    # a distorted image, the board towards a corner: the pose is right with the distortion model
    # (and 14 mm off without it)
    cam = PinholeCamera(CAM.fx, CAM.fy, CAM.cx, CAM.cy, CAM.width, CAM.height, (-0.2, 0.08, 0.001, -0.001, 0.0))
    scene = board_scene(cells.sim, "charuco")
    T = look_at([0.95, 0.0, 0.85], T_WORLD_CAMERA[:3, 3]) @ pose([0.3, 0.15, 0.2], [0.0, 0.0, 0.0])
    T[:3, 3] += invert_transform(T_WORLD_CAMERA)[:3, :3].T @ [0.12, 0.08, 0.0]
    scene.set_pose("board", T)
    bgr, _ = scene.render(cam, T_WORLD_CAMERA)
    T_true = invert_transform(T_WORLD_CAMERA) @ T
    dt, dr = pose_error(detect_charuco(bgr, cam, CHARUCO).T_camera_board, T_true)
    assert dt < 0.0005 and np.degrees(dr) < 0.1
    assert pose_error(detect_charuco(bgr, CAM, CHARUCO).T_camera_board, T_true)[0] > 0.005


def test_charuco_too_little_of_the_board_gives_none(cells):
    scene = board_scene(cells.sim, "charuco")
    T = look_at([0.95, 0.0, 0.85], T_WORLD_CAMERA[:3, 3])
    T[:3, 3] += invert_transform(T_WORLD_CAMERA)[:3, :3].T @ [0.62, 0.0, 0.0]  # almost all out of the image
    scene.set_pose("board", T)
    bgr, _ = scene.render(CAM, T_WORLD_CAMERA)
    assert detect_charuco(bgr, CAM, CHARUCO) is None
    assert detect_charuco(np.full((480, 640, 3), 128, np.uint8), CAM, CHARUCO) is None
    # another dictionary's markers are not this board's
    other = CharucoBoard(CHARUCO.squares, CHARUCO.square_size, CHARUCO.marker_size, "DICT_6X6_50")
    scene2 = board_scene(cells.sim, "charuco")
    scene2.set_pose("board", look_at([0.95, 0.0, 0.85], T_WORLD_CAMERA[:3, 3]))
    bgr, _ = scene2.render(CAM, T_WORLD_CAMERA)
    assert detect_charuco(bgr, CAM, other) is None and detect_charuco(bgr, CAM, CHARUCO) is not None


def test_bad_charuco_inputs_raise():
    img = np.zeros((480, 640), np.uint8)
    for kwargs, name in ((dict(squares=(2, 5)), "squares"), (dict(squares=(5.5, 4)), "squares"),
                         (dict(squares=5), "squares"), (dict(square_size=0.0), "square_size"),
                         (dict(marker_size=0.05), "marker_size"), (dict(marker_size=-0.01), "marker_size"),
                         (dict(squares=(12, 10)), "squares"),  # 60 markers, DICT_4X4_50 has 50
                         (dict(square_size="4 cm"), "square_size"), (dict(marker_size=None), "marker_size")):
        with pytest.raises((InputError, LimitError), match=name):
            CharucoBoard(**kwargs)
    with pytest.raises(UnknownNameError, match="dictionary"):
        CharucoBoard(dictionary="DICT_3X3_9")
    with pytest.raises(InputError, match="board"):
        detect_charuco(img, CAM, "charuco")
    with pytest.raises(InputError, match="camera"):
        detect_charuco(img, "kinect", CHARUCO)
    with pytest.raises(InputError, match="uint8"):
        detect_charuco(img.astype(np.float32), CAM, CHARUCO)
    with pytest.raises(ShapeError, match="image size"):
        detect_charuco(img[:-1], CAM, CHARUCO)
    with pytest.raises(LimitError, match="min_corners"):
        detect_charuco(img, CAM, CHARUCO, min_corners=3)
    with pytest.raises(LimitError, match="px_per_square"):
        CHARUCO.image(4)
