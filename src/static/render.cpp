// dinemo::dinemo_static: the rasteriser for float and double meshes.
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/render/rasterizer.ipp"

namespace dinemo {
template void Rasterize<float>(const TriangleMesh<float>&, const Rigid3<float>&, const PinholeCamera<float>&,
                               const RasterOptions&, RasterBuffers&);
template void Rasterize<double>(const TriangleMesh<double>&, const Rigid3<double>&, const PinholeCamera<double>&,
                                const RasterOptions&, RasterBuffers&);
}  // namespace dinemo
