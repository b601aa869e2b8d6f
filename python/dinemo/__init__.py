"""dinemo: category-level pose estimation with neural mesh models.

The classes and functions are those of the C++ extension ``dinemo._dinemo``; docs/python.md
lists them, which calls copy their inputs, and what is not bound yet.
"""

from ._dinemo import (  # noqa: F401  (the package's public names)
    Error,
    Estimate,
    Mesh,
    NeuralMesh,
    PinholeCamera,
    PoseEstimator,
    Raster,
    Viewpoint,
    car_box,
    cuboid_template,
    load_neural_mesh,
    pascal3d_camera,
    pose_to_viewpoint,
    rasterize,
    read_mesh,
    save_neural_mesh,
    viewpoint_to_pose,
    write_mesh,
)

__all__ = [
    "Error",
    "Estimate",
    "Mesh",
    "NeuralMesh",
    "PinholeCamera",
    "PoseEstimator",
    "Raster",
    "Viewpoint",
    "car_box",
    "cuboid_template",
    "load_neural_mesh",
    "pascal3d_camera",
    "pose_to_viewpoint",
    "rasterize",
    "read_mesh",
    "save_neural_mesh",
    "viewpoint_to_pose",
    "write_mesh",
]
