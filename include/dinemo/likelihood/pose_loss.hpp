#pragma once
/// \file
/// PoseLoss: the exact likelihood loss L(T) of one neural mesh on one prepared image
/// (vmf.hpp), bound explicitly to the mesh, the image and the feature-map camera. Every
/// evaluation rasterises at the pose asked for; faces are an assignment, never differentiated.
/// What the dense polish and NeMo's Adam minimise, and what the estimator reports.

#include <Eigen/Core>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/likelihood/vmf.hpp"
#include "dinemo/render/rasterizer.hpp"

namespace dinemo {

template <int Dim = Eigen::Dynamic>
class PoseLoss {
 public:
  /// `nmesh` and `image` are referenced, not copied: they must outlive the PoseLoss. `image` is
  /// prepared (LikelihoodImage::Prepare) on a feature map of `camera`'s size.
  PoseLoss(const NeuralMesh<float, Dim>& nmesh, const LikelihoodImage& image, const PinholeCamera<double>& camera,
           RasterOptions raster_options = {})
      : nmesh_(&nmesh), image_(&image), camera_(camera), camera_f_(camera.Cast<float>()),
        raster_options_(raster_options) {
    camera.Check("PoseLoss camera");
    DINEMO_CHECK(camera.width == image.width() && camera.height == image.height(), "PoseLoss: camera is ",
                 camera.width, "x", camera.height, " but the feature map is ", image.width(), "x", image.height());
    DINEMO_CHECK(nmesh.FeatureDim() == static_cast<Eigen::Index>(image.features.dim), "PoseLoss: neural mesh has D = ", nmesh.FeatureDim(),
                 " but the feature map has D = ", image.features.dim);
  }

  /// L at T_cam_obj (lower is better).
  double Loss(const Rigid3d& T_cam_obj) {
    Rasterize(T_cam_obj);
    return EvaluateLoss<Dim>(*image_, raster_, *nmesh_);
  }

  /// L at T_cam_obj and, when `gradient` is not null, ∂L/∂ξ of the left twist ξ = (ρ, φ)
  /// (core/se3.hpp) at the faces of T.
  double LossAndGradient(const Rigid3d& T_cam_obj, Eigen::Matrix<double, 6, 1>* gradient) {
    Rasterize(T_cam_obj);
    return EvaluateLossAndGradient<Dim>(*image_, raster_, *nmesh_, T_cam_obj, camera_, gradient);
  }

  /// The silhouette-smoothed loss L + LossScale()·S (SilhouetteSum, vmf.hpp) at T_cam_obj and,
  /// when `gradient` is not null, its ∂/∂ξ at the faces of T. Unlike L's, this gradient includes
  /// what coverage of the silhouette's pixels gains or loses. The mesh's edges are built on the
  /// first call.
  double SmoothLossAndGradient(const Rigid3d& T_cam_obj, Eigen::Matrix<double, 6, 1>* gradient) {
    if (edges_.edges.empty()) edges_.Build(nmesh_->mesh);
    const double L = LossAndGradient(T_cam_obj, gradient);  // rasterises T: SilhouetteSum reads raster_
    Eigen::Matrix<double, 6, 1> gs;
    const double S = SilhouetteSum<Dim>(*image_, raster_, *nmesh_, edges_, T_cam_obj, camera_, scratch_,
                                        gradient ? &gs : nullptr);
    const double scale = image_->LossScale();
    if (gradient) *gradient += scale * gs;
    return L + scale * S;
  }

  /// The faces, depths and barycentrics of the last evaluation.
  [[nodiscard]] const RasterBuffers& raster() const { return raster_; }
  [[nodiscard]] const NeuralMesh<float, Dim>& neural_mesh() const { return *nmesh_; }
  [[nodiscard]] const LikelihoodImage& image() const { return *image_; }
  [[nodiscard]] const PinholeCamera<double>& camera() const { return camera_; }

  /// Rasterises the mesh at T_cam_obj into `out` with this loss's camera and options.
  void RasterizeInto(const Rigid3d& T_cam_obj, RasterBuffers& out) const {
    dinemo::Rasterize<float>(nmesh_->mesh, T_cam_obj.Cast<float>(), camera_f_, raster_options_, out);
  }

 private:
  void Rasterize(const Rigid3d& T_cam_obj) { RasterizeInto(T_cam_obj, raster_); }

  const NeuralMesh<float, Dim>* nmesh_;
  const LikelihoodImage* image_;
  PinholeCamera<double> camera_;
  PinholeCamera<float> camera_f_;
  RasterOptions raster_options_;
  RasterBuffers raster_;
  MeshEdges edges_;
  SilhouetteScratch scratch_;
};

}  // namespace dinemo
