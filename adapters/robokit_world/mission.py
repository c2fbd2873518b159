"""The whole mission of the cell, phase by phase: map, localize, calibrate, detect, allocate, deliver.

What the thesis did with ROS (gmapping, amcl, move_base, MoveIt, OpenCV), end to end in the
kinematic world of :mod:`robokit_world.world`, with robokit's algorithms only seeing what a real
robot would see (scans, odometry, images, joint angles) and the world judging from the truth.

Phases and the methods that run them
    1. ``mapping`` (:meth:`Mission.phase_mapping`): the first cart drives a route through the house
       with :class:`robokit.slam.GMapping`; the map is saved in map_server format and compared
       with the true map (precision and recall of occupied cells within one cell);
    2. ``localization`` (:meth:`Mission.phase_localization`): one :class:`robokit.slam.AMCL` per
       cart on the saved map, initialised with a cloud around the cart's known start pose;
    3. ``calibration`` (:meth:`Mission.phase_calibration`): eye-to-hand calibration of the fixed
       camera: the arm shows a chessboard to the camera from several poses;
       :func:`robokit.vision.calibration.detect_chessboard` and
       :func:`~robokit.vision.calibration.calibrate_hand_eye` give ``T_base_camera``; the nominal
       mounting pose is used only to choose the stations;
    4. ``detection`` (:meth:`Mission.phase_detection`): :func:`robokit.vision.detect_parts` on the
       camera's colour and depth images with the calibrated extrinsics; each part's world
       position goes to the arm;
    5. ``allocation`` (:meth:`Mission.phase_allocation`): travel costs from the global planner,
       parts assigned to carts by :func:`robokit_world.allocation.allocate`;
    6. ``delivery`` (:meth:`Mission.phase_delivery`): all carts run at once, each in its own
       thread on one shared simulated clock (:class:`Lockstep`), through *to loading pose*
       (waiting at a queue pose while another cart is loaded), *loading*
       (:class:`robokit_world.loading.Loader`: pick and place of each of its parts onto the deck,
       at the place where the cart's own AMCL estimate says it stopped) and *return home*;
       navigation is :class:`robokit.planning.navigation.Navigator` (move_base's loop: AMCL,
       costmap with the laser's obstacle layer, A*, regulated pure pursuit, recoveries) driving
       the cart through :class:`CartRobot`;
    7. ``judge`` (:meth:`Mission.phase_judge`): the world's truth: every part on a deck, no
       collision, every cart home within tolerance; the accuracies.

Failure handling
    Every phase runs inside :meth:`Mission._run_phase`: an exception becomes a failed phase with a
    message, never a traceback; a component that does not exist yet (another engineer's module
    still being written) gives ``"not available yet: <what>"``. When mapping fails the later
    phases use the true map and the summary says so (``map_source``), so that the rest of the
    pipeline still runs; such a run is never a success. Parts that are not found or out of reach
    are skipped and reported, the others still delivered.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robokit.spatial import invert_transform, pose_error, wrap_angle

from .allocation import allocate
from .config import MissionConfig
from .floorplan import SitePlan, site_plan
from .world import FINGERTIP_HEIGHT, World, pose_matrix

__all__ = ["Mission", "PhaseResult", "NotAvailable", "run_mission"]


class NotAvailable(RuntimeError):
    """A component of robokit that this phase needs does not exist (yet)."""


def need(module: str, name: str | None = None):
    """Import ``module`` (and get ``name`` from it), or raise :class:`NotAvailable` saying what is missing."""
    import importlib

    what = f"{module}.{name}" if name else module
    try:
        mod = importlib.import_module(module)
        return getattr(mod, name) if name else mod
    except (ImportError, AttributeError) as exc:
        raise NotAvailable(f"not available yet: {what} ({exc})") from None


@dataclass
class PhaseResult:
    """One phase: name, success, wall-clock seconds, simulated seconds, a message, extra data."""

    name: str
    ok: bool
    seconds: float
    message: str
    sim_seconds: float = 0.0
    data: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"ok": bool(self.ok), "seconds": round(float(self.seconds), 3),
                "sim_seconds": round(float(self.sim_seconds), 2), "message": self.message}


class PhaseFailed(RuntimeError):
    """A phase ends unsuccessfully with this message (an expected failure, not a bug)."""


# ----------------------------------------------------------------------------------------------
# the arm of the cell


def cell_arm(cfg: MissionConfig):
    """The UR10e with the Robotiq 2F-85's TCP and, when available, the URDF's collision geometry.

    ``robokit.models.ur_arm(name, gripper="robotiq_2f85")`` when robokit offers it (geometry,
    fingers held open, TCP). Otherwise, built here: ``robokit.models.ur_arm`` gives the analytic IK; ``robokit.models.load_urdf`` on the project's
    UR10e + gripper URDF gives the links and collision shapes. The shapes are placed in the URDF's
    link frames, the D-H model's chain frames differ from those by a constant transform per link
    (both frames are fixed to the same body), so each link's pose in its D-H frame is
    ``T_dh_urdf @ T_urdf_link`` with ``T_dh_urdf = fk_all_dh(q)^-1 fk_all_urdf(q)`` at any ``q``
    (taken at q = 0; the tests check that link poses agree at random ``q``).
    """
    import dataclasses
    import inspect

    ur_arm = need("robokit.models", "ur_arm")
    if "gripper" in inspect.signature(ur_arm).parameters:
        # robokit's own wiring: URDF collision geometry, fingers held open, the gripper's TCP
        return ur_arm(cfg.arm.model, gripper="robotiq_2f85")
    T_tool0_tcp = need("robokit.models.robotiq", "T_TOOL0_TCP")
    arm = ur_arm(cfg.arm.model, T_tip_tcp=np.array(T_tool0_tcp))
    if arm.collision_shapes:
        return arm
    try:
        from robokit.models import load_urdf, ur10e_urdf_path
        from robokit.models.urdf import ur10e_srdf_path

        geo = load_urdf(ur10e_urdf_path(), srdf=ur10e_srdf_path())
    except (ImportError, AttributeError, OSError, ValueError):
        return arm  # no collision geometry: the planner will say so
    q0 = np.zeros(arm.n_joints)
    T_dh_urdf = np.linalg.inv(arm.fk_all(q0)) @ geo.fk_all(q0)
    T_frame_link = np.array([T_dh_urdf[f] @ geo.T_frame_link[i] for i, f in enumerate(geo.link_frame)])
    return dataclasses.replace(arm, links=geo.links, link_frame=geo.link_frame, T_frame_link=T_frame_link,
                               collision_shapes=geo.collision_shapes,
                               disabled_collision_pairs=geo.disabled_collision_pairs,
                               held_joint_values=geo.held_joint_values, urdf_path=geo.urdf_path)


# ----------------------------------------------------------------------------------------------
# concurrency: several carts (and the arm) share one simulated clock


class TimeLimit(RuntimeError):
    """The simulated time budget of the delivery ran out."""


class Lockstep:
    """One simulated clock shared by activities that run in their own threads, taking turns.

    Each cart's navigation (``robokit.planning.Navigator.navigate_to``, which loops until the goal
    and calls ``robot.step(dt)`` itself) and its loading run in a thread per cart. Within one step
    of the clock the threads run one at a time, in the order they joined, each until it asks for
    the next step; when every active thread has asked, the world advances once and the first
    thread's turn comes again. So the carts drive "at the same time" in simulated time, while
    their computations never overlap: the outcome depends on the seed only, not on how the
    operating system schedules threads (nor on numba's thread pool being shared between them).
    """

    def __init__(self, world, t_limit: float):
        import threading

        self.world = world
        self.t_limit = t_limit
        self.cond = threading.Condition()
        self.order: list = []
        self.active: set = set()
        self.arrived: set = set()
        self.running = None
        self.generation = 0
        self.expired = False

    def join(self, who: str) -> None:
        with self.cond:
            self.order.append(who)
            self.active.add(who)
            if self.running is None:
                self.running = who

    def begin(self, who: str) -> None:
        """Block until it is ``who``'s turn to run for the first time."""
        with self.cond:
            self.cond.wait_for(lambda: self.running == who or self.expired)

    def leave(self, who: str) -> None:
        with self.cond:
            self.active.discard(who)
            self.arrived.discard(who)
            if self.running == who or self.running is None:
                self._next_turn()
            self.cond.notify_all()

    def _next_turn(self) -> None:
        waiting = [w for w in self.order if w in self.active and w not in self.arrived]
        if waiting:
            self.running = waiting[0]
            return
        if not self.active:
            self.running = None
            return
        self.world.step()
        self.generation += 1
        self.arrived.clear()
        if self.world.time > self.t_limit:
            self.expired = True
        self.running = next(w for w in self.order if w in self.active)

    def step(self, who: str) -> None:
        with self.cond:
            if self.expired:
                raise TimeLimit(f"the delivery's time budget ({self.t_limit:.0f} s of simulated time) ran out")
            g = self.generation
            self.arrived.add(who)
            self._next_turn()
            self.cond.notify_all()
            self.cond.wait_for(lambda: (self.generation != g and self.running == who) or self.expired)
            if self.generation == g:
                self.arrived.discard(who)
                raise TimeLimit(f"the delivery was stopped at {self.world.time:.0f} s of simulated time")


class CartRobot:
    """A cart of the world as ``robokit.planning.navigation.RobotInterface`` (sensors, commands, clock)."""

    def __init__(self, mission: "Mission", cart: str, clock: Lockstep):
        self.m, self.cart, self.clock = mission, cart, clock

    def read_odometry(self) -> np.ndarray:
        return self.m.world.odometry(self.cart)

    def read_scan(self):
        scan = self.m.world.scan(self.cart)
        self.m.last_scan[self.cart] = scan
        return scan

    def send_velocity(self, v: float, omega: float) -> None:
        self.m.world.command(self.cart, v, omega)

    def step(self, dt: float) -> None:
        self.clock.step(self.cart)


# ----------------------------------------------------------------------------------------------
# the mission


class Mission:
    """One run of the mission from a configuration (see the module docstring).

    Parameters
    ----------
    cfg : MissionConfig
    out : path, optional
        Report folder; map files are written there during the run.
    log : callable, optional
        Progress output (``print`` by default; ``lambda s: None`` for silence).
    """

    def __init__(self, cfg: MissionConfig, out=None, log=print, arm_planner=None):
        self.cfg = cfg
        #: the pick-and-place planner (None: robokit.planning's, see loading.plan_pick_and_place)
        self.arm_planner = arm_planner
        self.truth_notes: list = []
        self.out = Path(out) if out is not None else None
        self.log = log
        self.phases: list[PhaseResult] = []
        self.errors: list[str] = []
        self.site: SitePlan = site_plan(cfg)
        self.arm = None
        self.world: World | None = None
        self.grid = None
        self.map_source = "none"
        self.map_accuracy: dict = {}
        self.mapping_final_pose = None
        self.mapping_estimate = np.zeros((0, 3))
        self.mapping_truth = np.zeros((0, 3))
        self.amcl: dict = {}
        self.costmaps: dict = {}
        self.last_scan: dict = {}
        self.loc_errors: dict = {}
        self.particle_snapshots: list = []
        self.nav_paths: dict = {}
        self.T_world_camera_est = None
        self.calibration: dict = {}
        self.detections: list = []
        self.detection_image = None
        self.targets: dict = {}
        self.part_results: dict = {}
        self.allocation = None
        self.schedule: list = []
        self.arm_segments: list = []
        self.judgement: dict = {}
        self.placement_errors: list = []
        import threading

        self._lock = threading.Lock()

    # -- running ---------------------------------------------------------------------------------

    def run(self) -> dict:
        """Run every phase in order and return the summary (never raises for a failed phase)."""
        t0 = time.perf_counter()
        self._run_phase("setup", self.phase_setup)
        if self.world is None:
            return self.summary(time.perf_counter() - t0)
        for name, fn in (("mapping", self.phase_mapping), ("localization", self.phase_localization),
                         ("calibration", self.phase_calibration), ("detection", self.phase_detection),
                         ("allocation", self.phase_allocation), ("delivery", self.phase_delivery),
                         ("judge", self.phase_judge)):
            self._run_phase(name, fn)
        return self.summary(time.perf_counter() - t0)

    def _run_phase(self, name: str, fn) -> PhaseResult:
        self._n_top = getattr(self, "_n_top", 0) + 1
        self.log(f"[{self._n_top}] {name} ...")
        t0 = time.perf_counter()
        sim0 = self.world.time if self.world is not None else 0.0
        data = {}
        try:
            message = fn() or "ok"
            ok = True
        except NotAvailable as exc:
            ok, message = False, str(exc)
        except PhaseFailed as exc:
            ok, message = False, str(exc)
        except Exception as exc:  # a bug or an unexpected input: reported, the mission goes on
            ok, message = False, f"{type(exc).__name__}: {exc}"
            data["traceback"] = traceback.format_exc(limit=6)
        if self.world is not None:
            self.world.stop_all()
            self.world.record_frame()
        sim = (self.world.time if self.world is not None else 0.0) - sim0
        result = PhaseResult(name, ok, time.perf_counter() - t0, message, sim, data)
        self.phases.append(result)
        if not ok:
            self.errors.append(f"{name}: {message}")
        self.log(f"    {'ok' if ok else 'FAILED'} in {result.seconds:.1f} s (sim {sim:.1f} s): {message}")
        return result

    # -- helpers used by the phases and by Drive ---------------------------------------------------

    def estimate(self, cart: str) -> np.ndarray:
        """The cart's own pose estimate (AMCL; before localization: its known start pose)."""
        if cart in self.amcl:
            return self._est[cart].copy()
        return np.asarray(self.world.carts[cart].cfg.start, dtype=float)

    def localize(self, cart: str) -> np.ndarray:
        """Scan, update the cart's AMCL with odometry and scan, record the error vs the truth."""
        scan = self.world.scan(cart)
        self.last_scan[cart] = scan
        est = self.amcl[cart].update(self.world.odometry(cart), scan)
        self._record_estimate(cart, est)
        return self._est[cart].copy()

    def _record_estimate(self, cart: str, est) -> None:
        self._est[cart] = np.asarray(est.pose, dtype=float).copy()
        true = self.world.true_pose(cart)
        err = float(np.hypot(*(self._est[cart][:2] - true[:2])))
        self.loc_errors.setdefault(cart, []).append((self.world.time, err, abs(float(wrap_angle(self._est[cart][2] - true[2])))))
        if est.updated and len(self.loc_errors[cart]) % 80 == 1:
            self.snapshot(cart, f"{cart} t={self.world.time:.0f}s")

    def snapshot(self, cart: str, label: str) -> None:
        """Keep a subsample of the cart's AMCL particles for the map figure."""
        a = self.amcl.get(cart)
        if a is None or a.particles is None:
            return
        p = np.asarray(a.particles)
        step = max(1, len(p) // 300)
        self.particle_snapshots.append((label, cart, p[::step, :3].copy()))

    # -- phases ------------------------------------------------------------------------------------

    def phase_setup(self) -> str:
        try:
            self.arm = cell_arm(self.cfg)
            arm_msg = f"arm {self.arm.name} with {len(self.arm.collision_shapes)} collision shapes"
        except NotAvailable as exc:
            self.arm = None
            arm_msg = str(exc)
            self.errors.append(f"setup: {exc}")
        self.world = World(self.cfg, self.site, self.arm)
        self._est = {}
        if self.out is not None:
            self.out.mkdir(parents=True, exist_ok=True)
        return f"world with {len(self.world.carts)} cart(s), {len(self.world.parts)} part(s); {arm_msg}"

    def phase_mapping(self) -> str:
        """Drive the mapping route with GMapping; save the map; measure it against the truth.

        The route is driven by a plain go-to-waypoint rule on the mapper's own pose estimate (the
        last processed pose moved on by odometry), as a person would drive the cart with a
        joystick along a planned tour; it is not a navigation algorithm (there is no map yet).
        """
        try:
            return self._mapping()
        except (NotAvailable, PhaseFailed, Exception):
            self.grid = self.site.true_grid
            self.map_source = "truth (mapping failed; later phases use the true map)"
            raise

    def _mapping(self) -> str:
        GMapping = need("robokit.slam", "GMapping")
        GMappingParams = need("robokit.slam", "GMappingParams")
        from robokit.slam.pose2d import ominus, oplus

        m = self.cfg.mapping
        w = self.world
        cart = self.cfg.carts[0].name
        params = GMappingParams(particles=m.particles, delta=m.resolution, maxUrange=m.laser_max_range,
                                maxRange=m.laser_max_range, linearUpdate=m.linear_update,
                                angularUpdate=m.angular_update)
        slam = GMapping(params, seed=self.cfg.sub_seed("gmapping"), laser_offset=w.T_base_laser(cart),
                        initial_pose=np.asarray(self.cfg.carts[0].start, dtype=float))
        route = np.asarray(m.route, dtype=float)
        k = 1
        est = np.asarray(self.cfg.carts[0].start, dtype=float)
        odom_at_est = w.odometry(cart)
        next_scan = 0.0
        truth = []
        t_limit = w.time + 20.0 * sum(np.hypot(*np.diff(route, axis=0).T)) / m.speed + 60.0
        while k < len(route):
            if w.time >= next_scan:
                odom = w.odometry(cart)
                if slam.update(odom, w.scan(cart)):
                    est = slam.best_trajectory()[1][-1]
                    odom_at_est = odom
                next_scan = w.time + m.scan_every
            # the pose now: the mapper's last pose moved on by odometry since then
            pose = oplus(est, ominus(odom_at_est, w.odometry(cart)))
            d = route[k] - pose[:2]
            dist = float(np.hypot(*d))
            if dist < 0.15:
                k += 1
                continue
            err = float(wrap_angle(math.atan2(d[1], d[0]) - pose[2]))
            v = m.speed * max(0.0, math.cos(err)) if abs(err) < 0.6 else 0.0
            w.command(cart, min(v, 0.8 * dist + 0.05), max(-1.5, min(1.5, 2.0 * err)))
            w.step()
            truth.append(w.true_pose(cart))
            if w.time > t_limit:
                raise PhaseFailed(f"mapping route not finished within {t_limit:.0f} s (waypoint {k} of {len(route) - 1})")
        w.stop_all()
        for _ in range(10):  # let the cart come to rest
            w.step()
        # where the mapping cart is now, by its own estimate (its localization starts from here)
        self.mapping_final_pose = oplus(est, ominus(odom_at_est, w.odometry(cart)))
        self.grid = slam.best_map()
        self.map_source = "GMapping"
        self.mapping_estimate = slam.best_trajectory()[1]
        self.mapping_truth = np.array(truth) if truth else np.zeros((0, 3))
        if self.out is not None:
            (self.out / "map").mkdir(parents=True, exist_ok=True)
            self.grid.save(self.out / "map" / "map.yaml")
        self.map_accuracy = map_accuracy(self.grid, self.site.true_grid)
        # the map the carts navigate and localize on: small unknown holes in free space filled
        # (cells no beam happened to cross), as one cleans a saved map before using it
        self.grid, filled = fill_unknown_holes(self.grid)
        acc = self.map_accuracy
        return (f"{slam.n_processed} scans, map {self.grid.width}x{self.grid.height} cells; occupied cells within one cell "
                f"of a true wall: precision {acc['precision']:.3f}, recall {acc['recall']:.3f}; {filled} unknown hole cells "
                f"filled for navigation")

    def phase_localization(self) -> str:
        # the site after mapping: obstacles that are on no map appear now (a fault scenario's box)
        self.world.place_dynamic_obstacles()
        #: where each cart's true path stood when mapping ended (the delivery's part starts here)
        self.path_index_after_mapping = {n: len(c.path) for n, c in self.world.carts.items()}
        AMCL = need("robokit.slam", "AMCL")
        AMCLParams = need("robokit.slam", "AMCLParams")
        Costmap = need("robokit.planning", "Costmap")
        if self.grid is None:
            raise PhaseFailed("no map")
        lc, nav = self.cfg.localization, self.cfg.navigation
        params = AMCLParams(min_particles=lc.min_particles, max_particles=lc.max_particles,
                            update_min_d=lc.update_min_d, update_min_a=lc.update_min_a,
                            laser_max_beams=lc.laser_max_beams, laser_sigma_hit=lc.laser_sigma_hit,
                            odom_alpha1=lc.odom_alpha, odom_alpha2=lc.odom_alpha, odom_alpha3=lc.odom_alpha,
                            odom_alpha4=lc.odom_alpha)
        msgs = []
        for name, c in self.world.carts.items():
            T_bl = self.world.T_base_laser(name)
            a = AMCL(self.grid, params, seed=self.cfg.sub_seed("amcl", name), T_base_laser=T_bl)
            # the mapping cart starts from the mapper's estimate, the others from their known start
            start = self.mapping_final_pose if (name == self.cfg.carts[0].name and self.mapping_final_pose is not None) \
                else np.asarray(c.cfg.start, dtype=float)
            a.initialize(start,
                         np.diag([lc.initial_sigma_xy**2, lc.initial_sigma_xy**2, lc.initial_sigma_theta**2]))
            self.amcl[name] = a
            self._est[name] = np.asarray(start, dtype=float)
            self.costmaps[name] = Costmap(self.grid, nav.robot_radius, nav.inflation_radius, T_base_laser=T_bl)
            est = self.localize(name)
            self.snapshot(name, f"{name} start")
            msgs.append(f"{name} at {est.round(2).tolist()}")
        return f"AMCL on the {self.map_source} map; " + ", ".join(msgs)

    def phase_calibration(self) -> str:
        detect_chessboard = need("robokit.vision.calibration", "detect_chessboard")
        calibrate_hand_eye = need("robokit.vision.calibration", "calibrate_hand_eye")
        look_at = need("robokit.vision.camera", "look_at")
        from .camera_sim import NoiseModel, chessboard_corners

        if self.arm is None:
            raise NotAvailable("not available yet: the arm model (robokit.models.ur_arm)")
        v = self.cfg.vision
        camera = self.camera()
        T_world_cam_nominal = look_at(v.camera_eye, v.camera_target)
        squares, square = (9, 6), 0.04
        corners = chessboard_corners(squares, square)
        # the board hangs 5 cm in front of the TCP, its face looking along the TCP's z
        T_tcp_board = np.eye(4)
        T_tcp_board[2, 3] = 0.05
        rng = np.random.default_rng(self.cfg.sub_seed("calibration"))
        T_base_world = invert_transform(self.world.T_world_base)
        fwd = T_world_cam_nominal[:3, 2]
        A, B = [], []
        q_ref = np.asarray(self.cfg.arm.home_q, dtype=float)
        tries = 0
        while len(A) < v.calibration_poses and tries < 10 * v.calibration_poses:
            tries += 1
            centre = np.asarray(v.camera_target) + np.array([0.0, 0.0, 0.35]) + rng.uniform(-0.12, 0.12, 3)
            tilt = rng.uniform(-0.35, 0.35, 2)
            z_b = -fwd + 0.5 * np.array([tilt[0], tilt[1], 0.0])
            z_b /= np.linalg.norm(z_b)
            T_world_board = look_at_z(centre, z_b, rng.uniform(-0.5, 0.5))
            T_world_tcp = T_world_board @ invert_transform(T_tcp_board)
            Q = self.arm.ik_tcp(T_base_world @ T_world_tcp, q_ref=q_ref)
            if len(Q) == 0:
                continue
            q = Q[0]
            self.world.set_arm(q)
            scene = self.world.camera_scene()
            scene.add_chessboard("board", T_world_board, squares=squares, square_size=square)
            noise = NoiseModel() if self.cfg.noise.camera else None
            bgr, depth = scene.render(camera, self.world.T_world_camera(), noise=noise,
                                      seed=self.cfg.sub_seed("calib_image", len(A)))
            obs = detect_chessboard(bgr, camera, (squares[0] - 1, squares[1] - 1), corners)
            if obs is None or obs.reprojection_rms > 1.0:
                continue
            A.append(self.arm.fk(q))
            B.append(obs.T_camera_board)
        self.world.set_arm(q_ref)
        if len(A) < 3:
            raise PhaseFailed(f"the board was seen from only {len(A)} of {tries} arm poses (need 3)")
        # robust: drop stations whose loop residual is far above the others (a board pose that
        # solvePnP got wrong), and solve again
        A, B = np.array(A), np.array(B)
        keep = np.ones(len(A), dtype=bool)
        for _ in range(3):
            res = calibrate_hand_eye(A[keep], B[keep], setup="eye_to_hand")
            r = res.residual_translation
            limit = max(3.0 * float(np.median(r)), 0.002)
            if np.all(r <= limit) or keep.sum() - np.count_nonzero(r > limit) < 4:
                break
            idx = np.flatnonzero(keep)
            keep[idx[r > limit]] = False
        dropped = int((~keep).sum())
        self.T_world_camera_est = self.world.T_world_base @ res.T
        t_err, r_err = pose_error(self.T_world_camera_est, self.world.T_world_camera())
        n_err, _ = pose_error(T_world_cam_nominal, self.world.T_world_camera())
        self.calibration = {"stations": int(keep.sum()), "dropped_stations": dropped, "rms_residual_m": res.rms_translation,
                            "error_vs_truth_m": float(t_err), "error_vs_truth_deg": float(np.degrees(r_err)),
                            "nominal_vs_truth_m": float(n_err)}
        return (f"{int(keep.sum())} stations ({dropped} dropped as outliers), camera pose error vs truth {t_err * 1000:.1f} mm / {np.degrees(r_err):.2f} deg "
                f"(nominal mount was {n_err * 1000:.1f} mm off)")

    def camera(self):
        PinholeCamera = need("robokit.vision.camera", "PinholeCamera")
        v = self.cfg.vision
        cam = getattr(PinholeCamera, v.camera)()
        return cam.scaled(v.image_scale) if v.image_scale != 1.0 else cam

    def phase_detection(self) -> str:
        detect_parts = need("robokit.vision", "detect_parts")
        DetectionParams = need("robokit.vision", "DetectionParams")
        from .camera_sim import NoiseModel, draw_detections

        if self.T_world_camera_est is None:
            raise PhaseFailed("no calibrated camera pose (calibration failed); the nominal pose is not used")
        camera = self.camera()
        noise = NoiseModel() if self.cfg.noise.camera else None
        bgr, depth = self.world.camera_scene().render(camera, self.world.T_world_camera(), noise=noise,
                                                      seed=self.cfg.sub_seed("detection_image"))
        # the cell knows its part catalogue: touching parts of the same height are split by it
        catalogue = sorted({tuple(p.size) for p in self.cfg.parts}) or None
        dets = detect_parts(bgr, depth, camera, self.T_world_camera_est, colors=self.cfg.vision.colors,
                            params=DetectionParams(part_sizes=catalogue))
        self.detections = dets
        if self.out is not None:
            self.detection_image = self.out / "detection.png"
            draw_detections(bgr, dets, self.detection_image)
        usable = 0
        for i, d in enumerate(dets):
            name = f"det{i}_{d.color}"
            if d.depth_missing or d.touches_border or not np.all(np.isfinite(d.position_world)):
                self.targets[name] = {"detection": d, "usable": False, "reason": "no reliable position (depth or border)"}
                continue
            if catalogue is not None and d.part_index < 0:
                self.targets[name] = {"detection": d, "usable": False,
                                      "reason": "matches no part of the catalogue (touching parts not told apart?)"}
                continue
            usable += 1
            self.targets[name] = {"detection": d, "usable": True, "reason": ""}
        # the truth: which true part each detection is (for judging only)
        for name, t in self.targets.items():
            p = t["detection"].position_world
            best, dist = None, np.inf
            for part in self.world.parts.values():
                top = part.T_world_part[:3, 3] + np.array([0.0, 0.0, part.half_height])
                dd = float(np.linalg.norm(top - p)) if np.all(np.isfinite(p)) else np.inf
                if dd < dist:
                    best, dist = part.name, dd
            t["true_part"], t["true_error_m"] = (best, dist) if dist < 0.05 else (None, dist)
        errs = [t["true_error_m"] for t in self.targets.values() if t["true_part"] is not None]
        self.detection_error = float(np.mean(errs)) if errs else float("nan")
        return f"{len(dets)} part(s) found, {usable} usable; mean position error vs truth {self.detection_error * 1000:.1f} mm"

    def phase_allocation(self) -> str:
        plan_path = need("robokit.planning", "plan_path")
        usable = [n for n, t in self.targets.items() if t["usable"]]
        # reachability first: a part the arm cannot grasp from above is reported and skipped
        if self.arm is not None:
            for n in list(usable):
                if not self._reachable(self.targets[n]["detection"]):
                    self.targets[n]["usable"] = False
                    self.targets[n]["reason"] = "beyond the arm's reach (no IK solution for the grasp)"
                    usable.remove(n)
        carts = list(self.world.carts)
        travel = []
        loading = np.asarray(self.cfg.cell.loading_pose)
        for c in carts:
            if c not in self.costmaps:
                travel.append(np.inf)
                continue
            r = plan_path(self.costmaps[c], self.estimate(c)[:2], loading[:2], allow_unknown=True)
            travel.append(2.0 * path_length(r.path) if r.success else np.inf)
        cap = np.array([self.world.carts[c].cfg.capacity for c in carts])
        # per part: about 10 s of arm time, at the carts' 0.4 m/s
        self.allocation = allocate(usable, carts, travel, cap, per_part=4.0)
        for n in self.allocation.unassigned:
            self.targets[n]["reason"] = "no cart with room left"
        parts_txt = "; ".join(f"{c}: {', '.join(p) or '-'}" for c, p in self.allocation.assignment.items())
        if not usable:
            raise PhaseFailed("no part to deliver")
        return f"{self.allocation.method}: {parts_txt}" + (f"; unassigned {list(self.allocation.unassigned)}" if self.allocation.unassigned else "")

    def _reachable(self, det) -> bool:
        T = self._grasp_pose(det, det.position_world)
        T_base = invert_transform(self.world.T_world_base) @ T
        pre = T_base.copy()
        pre[2, 3] += self.cfg.arm.approach
        return len(self.arm.ik_tcp(T_base)) > 0 and len(self.arm.ik_tcp(pre)) > 0

    def _grasp_pose(self, det, top_world) -> np.ndarray:
        """TCP pose (world) for a top-down grasp: z down, fingertips FINGERTIP_HEIGHT above the bottom."""
        height = float(det.size[2]) if np.isfinite(det.size[2]) else 0.08
        z = float(top_world[2]) - height + FINGERTIP_HEIGHT
        yaw = float(det.angle) if np.isfinite(det.angle) else 0.0
        T = pose_matrix(top_world[0], top_world[1], z, yaw)
        T[:3, :3] = T[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # TCP z points down
        return T

    def phase_delivery(self) -> str:
        if self.allocation is None:
            raise PhaseFailed("no allocation")
        if not self.amcl:
            raise PhaseFailed("no localization")
        import threading

        need("robokit.planning.navigation", "Navigator")
        w = self.world
        order = list(self.allocation.order)
        self.schedule = []
        clock = Lockstep(w, w.time + 400.0 + 300.0 * len(order))
        self._loading_queue = list(order)  # carts in the order they are loaded
        self._queue_free = list(range(len(self.cfg.cell.queue_poses)))
        self._results: dict = {}
        threads = []
        for c in order:
            clock.join(c)
            th = threading.Thread(target=self._cart_job, args=(c, clock), name=f"delivery-{c}", daemon=True)
            threads.append(th)
        for th in threads:
            th.start()
        deadline = time.perf_counter() + 1800.0  # wall clock: a safety net against a hang, never reached normally
        for th in threads:
            th.join(max(1.0, deadline - time.perf_counter()))
        if any(th.is_alive() for th in threads):
            with clock.cond:
                clock.expired = True
                clock.cond.notify_all()
            for th in threads:
                th.join(10.0)
            raise PhaseFailed("the delivery hung and was stopped after 30 min of wall-clock time")
        failed = [c for c in order if not self._results.get(c, False)]
        if failed:
            raise PhaseFailed(f"cart(s) {failed} did not complete their runs")
        return f"{len(order)} cart(s) loaded and returned home"

    def _cart_job(self, cart: str, clock: Lockstep) -> None:
        """One cart's run: (queue) -> loading pose -> loading -> home. Runs in its own thread."""
        ok = False
        clock.begin(cart)
        try:
            loading = np.asarray(self.cfg.cell.loading_pose, dtype=float)
            robot = CartRobot(self, cart, clock)
            if self._loading_queue[0] != cart:
                with clock.cond:
                    q = self._queue_free.pop(0) if self._queue_free else None
                if q is not None:
                    self._navigate(cart, robot, np.asarray(self.cfg.cell.queue_poses[q], dtype=float), "navigate to queue")
                self._event(cart, "waiting for the loading pose")
                while self._loading_queue[0] != cart:
                    robot.send_velocity(0.0, 0.0)
                    clock.step(cart)
                if q is not None:
                    with clock.cond:
                        self._queue_free.append(q)
            if not self._navigate(cart, robot, loading, "navigate to loading"):
                for n in self.allocation.assignment[cart]:
                    self.part_results.setdefault(n, {"delivered": False, "reason": f"{cart} did not reach the loading pose"})
                return
            est = self.estimate(cart)
            self._event(cart, f"loading {len(self.allocation.assignment[cart])} part(s); the cart believes it is at "
                              f"{est.round(3).tolist()}")
            from .loading import Loader

            loader = Loader(self, cart, list(self.allocation.assignment[cart]), est)
            t0 = self.world.time
            loader.run(lambda: clock.step(cart))
            s = loader.summary()
            self._event(cart, f"loaded: {s['message']}")
            self._phase_entry(f"loading {cart}", loader.ok, loader.wall, s["message"], self.world.time - t0)
            self._loading_queue.pop(0)
            ok = self._navigate(cart, robot, np.asarray(self.world.carts[cart].cfg.start, dtype=float), "return home")
        except TimeLimit as exc:
            self._phase_entry(f"{cart}", False, 0.0, str(exc), 0.0)
        except Exception as exc:  # noqa: BLE001 - reported in the summary, never a traceback
            self._phase_entry(f"{cart}", False, 0.0, f"{type(exc).__name__}: {exc}", 0.0)
        finally:
            if self._loading_queue and self._loading_queue[0] == cart:
                self._loading_queue.pop(0)
            self.world.command(cart, 0.0, 0.0)
            self._results[cart] = ok
            clock.leave(cart)

    def _navigate(self, cart: str, robot: CartRobot, goal, label: str) -> bool:
        """Drive ``cart`` to ``goal`` with robokit's Navigator on its costmap and AMCL; record it."""
        nav_mod = need("robokit.planning.navigation")
        pp = need("robokit.planning.local_control")
        nav = self.cfg.navigation
        params = nav_mod.NavigatorParams(control_rate=1.0 / self.cfg.clock.dt, max_time=nav.max_time,
                                         max_recoveries=nav.max_replans)
        ctrl = pp.PurePursuitParams(desired_linear_vel=nav.speed, xy_goal_tolerance=nav.xy_tolerance,
                                    yaw_goal_tolerance=nav.yaw_tolerance, inscribed_radius=nav.robot_radius,
                                    rotate_to_heading_angular_vel=1.0)
        navigator = nav_mod.Navigator(robot, self.costmaps[cart], lambda odom, scan: self._localize(cart, odom, scan),
                                      params, ctrl)
        self._event(cart, f"{label}: goal {np.asarray(goal).round(2).tolist()}")
        t0, w0 = self.world.time, time.perf_counter()
        result = navigator.navigate_to(np.asarray(goal, dtype=float))
        for p in result.paths:
            self.nav_paths.setdefault(cart, []).append((label, np.asarray(p).copy()))
        true = self.world.true_pose(cart)
        err = float(np.hypot(*(true[:2] - np.asarray(goal)[:2])))
        if result.success:
            msg = f"arrived {err:.3f} m from the goal (truth); {result.replans} plan(s), {result.recoveries} recovery(ies)"
        else:
            msg = f"{result.status.value}: {result.reason}"
        self._event(cart, f"{label}: {msg}")
        self._phase_entry(f"{label} {cart}", result.success, time.perf_counter() - w0, msg, self.world.time - t0)
        return result.success

    def _localize(self, cart: str, odom, scan) -> np.ndarray:
        est = self.amcl[cart].update(odom, scan)
        self._record_estimate(cart, est)
        return self._est[cart].copy()

    def _phase_entry(self, name, ok, wall, message, sim):
        # sub-phases of the delivery, recorded with their own times (they overlap in simulated time)
        with self._lock:
            base, k = name, 2
            names = {p.name for p in self.phases}
            while name in names:
                name, k = f"{base} ({k})", k + 1
            self.phases.append(PhaseResult(name, ok, wall, message, sim))
            if not ok:
                self.errors.append(f"{name}: {message}")
        self.log(f"    - {name}: {'ok' if ok else 'FAILED'} (sim {sim:.1f} s) {message}")

    def _event(self, cart, text):
        with self._lock:
            self.schedule.append({"time": round(self.world.time, 2), "cart": cart, "event": text})

    def phase_judge(self) -> str:
        w = self.world
        j = w.judge(self.cfg.navigation.home_tolerance)
        self.judgement = j
        problems = []
        delivered = [n for n, p in j["parts"].items() if p["support"] in w.carts]
        for name, part in w.parts.items():
            if part.support not in w.carts:
                reason = self._why_not_delivered(name)
                problems.append(f"{name} ({part.cfg.color}) not delivered: {reason}")
        for c, r in j["carts"].items():
            if not r["home"]:
                problems.append(f"{c} is {r['home_error_m']:.2f} m from home (tolerance {self.cfg.navigation.home_tolerance} m)")
        problems += [f"collision: {m}" for m in j["collisions"]]
        for p in problems:
            self.errors.append(f"judge: {p}")
        self.parts_delivered = len(delivered)
        if problems:
            raise PhaseFailed(f"{len(delivered)}/{len(w.parts)} parts on a deck; " + "; ".join(problems))
        return f"all {len(w.parts)} parts on a deck, no collision, every cart home"

    def _why_not_delivered(self, part: str) -> str:
        for n, t in self.targets.items():
            if t.get("true_part") == part:
                if not t["usable"]:
                    return t["reason"]
                r = self.part_results.get(n)
                if r is not None and r.get("reason"):
                    return r["reason"]
                if self.allocation is not None and n in self.allocation.unassigned:
                    return "no cart with room left"
                return "was detected, but not loaded"
        color = self.world.parts[part].cfg.color
        if color not in self.cfg.vision.colors:
            return f"not found by the camera (colour {color!r} is not one of the known colours {list(self.cfg.vision.colors)})"
        return "not found by the camera"

    # -- the result --------------------------------------------------------------------------------

    def summary(self, total_seconds: float) -> dict:
        """The summary dict (what ``summary.json`` holds)."""
        w = self.world
        parts_total = len(w.parts) if w is not None else len(self.cfg.parts)
        delivered = sum(1 for p in w.parts.values() if p.support in w.carts) if w is not None else 0
        loc = {}
        for c, errs in self.loc_errors.items():
            e = np.array([x[1] for x in errs])
            a = np.array([x[2] for x in errs])
            loc[c] = {"mean_m": float(e.mean()), "max_m": float(e.max()), "mean_deg": float(np.degrees(a.mean())),
                      "max_deg": float(np.degrees(a.max())), "updates": int(len(e))}
        pe = np.array(self.placement_errors) if self.placement_errors else np.zeros(0)
        all_ok = all(p.ok for p in self.phases)
        success = bool(w is not None and all_ok and delivered == parts_total and parts_total > 0 and not self.errors)
        return {
            "success": success,
            "parts_total": parts_total,
            "parts_delivered": delivered,
            "seed": self.cfg.seed,
            "quick": self.cfg.quick,
            "total_seconds": round(total_seconds, 2),
            "sim_seconds": round(w.time, 2) if w is not None else 0.0,
            "phases": {p.name: p.to_dict() for p in self.phases},
            "errors": list(self.errors),
            "map_source": self.map_source,
            "accuracy": {
                "map": self.map_accuracy,
                "localization": loc,
                "placement": ({"mean_m": float(pe.mean()), "max_m": float(pe.max()), "n": int(pe.size)} if pe.size else {}),
                "camera_calibration": self.calibration,
                "detection_mean_m": getattr(self, "detection_error", None),
            },
            "allocation": self.allocation.to_dict() if self.allocation is not None else None,
            # events of carts running in parallel threads: ordered by time, then cart (deterministic)
            "schedule": sorted(self.schedule, key=lambda e: (e["time"], e["cart"])),
            "parts": {n: {"color": p.cfg.color, "support": p.support, "xyz": p.T_world_part[:3, 3].round(4).tolist()}
                      for n, p in (w.parts.items() if w is not None else [])},
            "part_results": {n: {k: v for k, v in r.items() if k != "detection"} for n, r in self.part_results.items()},
            "judge": self.judgement,
        }


# ----------------------------------------------------------------------------------------------
# evaluation helpers


def map_accuracy(estimated, truth) -> dict:
    """Precision and recall of occupied cells, within one cell, of an estimated map against the truth.

    Precision: the fraction of the estimate's occupied cells within one cell of a true occupied
    cell. Recall: the fraction of the true occupied cells in the area the estimate knows (free or
    occupied there) that have an estimated occupied cell within one cell. Both grids are in the
    map frame; cells are compared through their centres.
    """
    from scipy import ndimage

    tol = 1.5 * truth.resolution
    true_occ = truth.occupied_mask()
    est_occ = estimated.occupied_mask()
    dist_true = ndimage.distance_transform_edt(~true_occ) * truth.resolution
    rows, cols = np.nonzero(est_occ)
    if rows.size == 0:
        return {"precision": 0.0, "recall": 0.0, "occupied_cells": 0}
    xy = estimated.index_to_world(rows, cols)
    tr, tc = truth.world_to_index(xy)
    inside = truth.in_bounds(tr, tc)
    d = np.full(rows.size, np.inf)
    d[inside] = dist_true[tr[inside], tc[inside]]
    precision = float(np.mean(d <= tol))
    # recall over true occupied cells whose position the estimate has seen
    dist_est = ndimage.distance_transform_edt(~est_occ) * estimated.resolution
    known = estimated.trinary() != -1
    known = ndimage.binary_dilation(known, iterations=2)
    rows, cols = np.nonzero(true_occ)
    xy = truth.index_to_world(rows, cols)
    er, ec = estimated.world_to_index(xy)
    inside = estimated.in_bounds(er, ec)
    seen = np.zeros(rows.size, dtype=bool)
    seen[inside] = known[er[inside], ec[inside]]
    dd = np.full(rows.size, np.inf)
    dd[inside] = dist_est[er[inside], ec[inside]]
    recall = float(np.mean(dd[seen] <= tol)) if seen.any() else 0.0
    return {"precision": precision, "recall": recall, "occupied_cells": int(est_occ.sum()),
            "true_occupied_seen": int(seen.sum())}


def fill_unknown_holes(grid, max_cells: int = 12):
    """A copy of ``grid`` with small unknown regions inside free space marked free; (grid, n_filled).

    An unknown region (8-connected) of at most ``max_cells`` cells that touches no occupied cell
    is a place no laser beam happened to cross between free cells, not unexplored space.
    """
    from scipy import ndimage

    tri = grid.trinary()
    unknown = tri == -1
    labels, n = ndimage.label(unknown, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return grid, 0
    sizes = ndimage.sum(unknown, labels, index=np.arange(1, n + 1))
    near_occ = ndimage.binary_dilation(tri == 100, structure=np.ones((3, 3), dtype=bool))
    touches = ndimage.maximum(near_occ, labels, index=np.arange(1, n + 1)) > 0
    border = np.zeros_like(unknown)
    border[[0, -1], :] = True
    border[:, [0, -1]] = True
    on_border = ndimage.maximum(border, labels, index=np.arange(1, n + 1)) > 0
    small = np.flatnonzero((sizes <= max_cells) & ~touches & ~on_border) + 1
    mask = np.isin(labels, small)
    out = grid.copy()
    out.log_odds[mask] = out.l_min
    return out, int(mask.sum())


def path_length(path) -> float:
    """Length (m) of a polyline (K, 2)."""
    p = np.asarray(path, dtype=float)
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T))) if len(p) > 1 else 0.0


def look_at_z(origin, z_axis, roll: float = 0.0) -> np.ndarray:
    """A pose at ``origin`` whose z axis is ``z_axis`` (unit), turned by ``roll`` about it."""
    z = np.asarray(z_axis, dtype=float)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = math.cos(roll), math.sin(roll)
    x, y = c * x + s * y, -s * x + c * y
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, origin
    return T


def run_mission(cfg: MissionConfig, out=None, log=print, arm_planner=None) -> tuple[dict, Mission]:
    """Run the mission of ``cfg``; write the report to ``out`` when given. Returns (summary, mission)."""
    mission = Mission(cfg, out, log, arm_planner)
    summary = mission.run()
    if out is not None:
        from .report import write_report

        try:
            write_report(mission, summary, out)
        except Exception as exc:  # the report must never turn a run into a traceback
            summary["errors"].append(f"report: {type(exc).__name__}: {exc}")
            summary["success"] = False
            from .report import write_summary

            write_summary(summary, out)
    return summary, mission
