#include "lvox/vecmath.h"

namespace lvox {

Transform Transform::inverse_affine() const {
    // Inverse of the 3x3 linear part by the adjugate, then the translation.
    const auto &a = m;
    double det = determinant3();
    double inv_det = 1.0 / det;
    double r[9] = {
        (a[5] * a[10] - a[6] * a[9]) * inv_det, (a[2] * a[9] - a[1] * a[10]) * inv_det, (a[1] * a[6] - a[2] * a[5]) * inv_det,
        (a[6] * a[8] - a[4] * a[10]) * inv_det, (a[0] * a[10] - a[2] * a[8]) * inv_det, (a[2] * a[4] - a[0] * a[6]) * inv_det,
        (a[4] * a[9] - a[5] * a[8]) * inv_det, (a[1] * a[8] - a[0] * a[9]) * inv_det, (a[0] * a[5] - a[1] * a[4]) * inv_det};
    Transform out;
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) out.m[i * 4 + j] = r[i * 3 + j];
        out.m[i * 4 + 3] = -(r[i * 3 + 0] * a[3] + r[i * 3 + 1] * a[7] + r[i * 3 + 2] * a[11]);
    }
    out.m[12] = out.m[13] = out.m[14] = 0.0;
    out.m[15] = 1.0;
    return out;
}

}  // namespace lvox
