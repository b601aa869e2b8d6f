"""dinemo: category-level pose estimation with neural mesh models.

The classes and functions are those of the C++ extension ``dinemo._dinemo``; docs/python.md
lists them, which calls copy their inputs, and what is not bound yet.
"""

from ._dinemo import (  # noqa: F401  (the package's public names)
    Dataset,
    Error,
    Estimate,
    Extractor,
    KeypointPair,
    Likelihood,
    Mesh,
    NeuralMesh,
    PinholeCamera,
    PoseEstimator,
    PoseRecord,
    Prediction,
    Raster,
    Record,
    RecordInput,
    TemplateFeatures,
    TexturedMesh,
    TrainingImage,
    Viewpoint,
    accuracy_curve,
    build_template_features,
    car_box,
    classical_extractor,
    coverage_box,
    cuboid_template,
    default_template_views,
    draw_pose,
    evaluate_poses,
    learn_neural_mesh,
    load_neural_mesh,
    load_record_input,
    mask_to_feature_map,
    measure_pseudo_labels,
    nearest_feature_match,
    pascal3d_camera,
    pck,
    pose_to_viewpoint,
    pseudo_labels,
    rasterize,
    read_dataset,
    read_ground_truth,
    read_image,
    read_keypoint_pair,
    read_mesh,
    read_predictions,
    read_textured_mesh,
    save_neural_mesh,
    transfer_points,
    viewpoint_to_pose,
    write_mesh,
    write_png,
    write_predictions,
)

try:  # the native backbones, where the module links dinemo::backbone
    from ._dinemo import dinov2_extractor  # noqa: F401
except ImportError:
    pass

__all__ = [name for name in dir() if not name.startswith("_")]
