"""Vision: pinhole RGB-D camera model, colour-based part detection, pixel to world, hand-eye calibration."""

from robokit._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "PinholeCamera": "camera",
        "detect_parts": "detection",
        "Detection": "detection",
        "DetectionParams": "detection",
        "NAMED_COLORS": "detection",
        "detect_thesis": "detection",
        "T_LINK_OPTICAL": "camera",
        "look_at": "camera",
        "optical_from_link": "camera",
        "link_from_optical": "camera",
        "transform_points": "camera",
        "detect_chessboard": "calibration",
        "detect_charuco": "calibration",
        "CharucoBoard": "calibration",
        "match_catalogue": "detection",
        "calibrate_hand_eye": "calibration",
        "HandEyeResult": "calibration",
        "BoardObservation": "calibration",
    },
)
