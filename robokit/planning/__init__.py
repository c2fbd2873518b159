"""Planning: trajectories and timing, collision scene and checking, motion planners, navigation."""

from robokit._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        # trajectories (trajectory.py, timing.py, cartesian.py)
        "Trajectory": "trajectory",
        "cubic": "trajectory",
        "quintic": "trajectory",
        "spline": "trajectory",
        "shortest_polynomial_duration": "trajectory",
        "trapezoidal": "timing",
        "time_optimal": "timing",
        "double_s": "timing",
        "cartesian_line": "cartesian",
        # collision and motion planning (scene.py, collision.py, rrt.py, ...)
        "Scene": "scene",
        "CollisionChecker": "collision",
        "plan": "motion_planner",
        "PlanStatus": "motion_planner",
        "PlanResult": "motion_planner",
        "PlannerParams": "motion_planner",
        "JointSpace": "space",
        "SphereChecker": "spheres",
        "SphereModel": "spheres",
        "exact_collisions": "spheres",
        "rrt_connect": "rrt",
        "RRTParams": "rrt",
        "AllowedCollisionMatrix": "acm",
        "compute_acm": "acm",
        "load_mbm_problems": "mbm",
        "load_mbm_robot": "mbm",
        "pick": "pick_place",
        "place": "pick_place",
        "box_grasps": "pick_place",
        "PickPlaceParams": "pick_place",
        # navigation (costmap.py, grid_search.py, local_control.py)
        "Costmap": "costmap",
        "plan_path": "grid_search",
        "GridPath": "grid_search",
        "PathStatus": "grid_search",
        "RegulatedPurePursuit": "local_control",
        "PurePursuitParams": "local_control",
        "Navigator": "navigation",
        "NavigatorParams": "navigation",
    },
)
