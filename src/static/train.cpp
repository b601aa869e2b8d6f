// dinemo::dinemo_static: the part-contrastive loss for float, which training uses.
#include "dinemo/train/part_contrastive_loss.hpp"
#include "dinemo/train/part_contrastive_loss.ipp"

namespace dinemo::train {
template class PartContrastiveLoss<float>;
}  // namespace dinemo::train
