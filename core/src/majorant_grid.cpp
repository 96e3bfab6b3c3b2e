#include "lvox/majorant_grid.h"

#include <algorithm>

namespace lvox {

MajorantGrid::MajorantGrid(const VoxelGrid &grid, const TransferFunction &tf, int block_size,
                           const MajorantGrid *coarser)
    : block_(block_size) {
    if (block_size < 1) throw std::invalid_argument("majorant block size must be >= 1");
    if (coarser && coarser->block_size() % block_size != 0)
        throw std::invalid_argument("the coarser majorant grid's block size must be a multiple of this one's");
    const int ratio = coarser ? coarser->block_size() / block_size : 1;
    bx_ = (grid.nx() + block_ - 1) / block_;
    by_ = (grid.ny() + block_ - 1) / block_;
    bz_ = (grid.nz() + block_ - 1) / block_;
    bounds_ = grid.voxel_bounds();
    sigma_max_.assign(size_t(bx_) * by_ * bz_, 0.0f);
    sigma_min_.assign(size_t(bx_) * by_ * bz_, 0.0f);
    global_max_ = 0.0f;
    for (int k = 0; k < bz_; ++k)
        for (int j = 0; j < by_; ++j)
            for (int i = 0; i < bx_; ++i) {
                // Inside an empty coarser block (whose bound covers this block's samples): empty.
                if (coarser && coarser->at(i / ratio, j / ratio, k / ratio) == 0.0f) continue;
                // Block (i,j,k) spans voxel coordinates [iB-0.5, (i+1)B-0.5]; trilinear samples there
                // read voxels iB-1 .. (i+1)B (one voxel of border on each side).
                float vmin, vmax;
                grid.range(i * block_ - 1, (i + 1) * block_, j * block_ - 1, (j + 1) * block_, k * block_ - 1,
                           (k + 1) * block_, vmin, vmax);
                float m = tf.max_sigma_t(vmin, vmax) * max_component(tf.extinction_color());
                const size_t b = (size_t(k) * by_ + j) * bx_ + i;
                sigma_max_[b] = m;
                sigma_min_[b] = tf.min_sigma_t(vmin, vmax) * min_component(tf.extinction_color());
                global_max_ = std::max(global_max_, m);
            }
}

size_t MajorantGrid::empty_blocks() const {
    return size_t(std::count(sigma_max_.begin(), sigma_max_.end(), 0.0f));
}

}  // namespace lvox
