// A 64-bit hash of what a scene holds, for caches keyed by content (the point cloud a camera-only
// change can reuse). Word-wise mixing: a 120 MB scan hashes in a few tens of milliseconds.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "lvox/rng.h"

namespace lvox {

class ContentHasher {
  public:
    void bytes(const void *data, size_t n) {
        const unsigned char *p = static_cast<const unsigned char *>(data);
        size_t words = n / 8;
        for (size_t i = 0; i < words; ++i) {
            uint64_t w;
            std::memcpy(&w, p + 8 * i, 8);
            h_ = mix64(h_ ^ w) + 0x9e3779b97f4a7c15ull;
        }
        uint64_t tail = 0;
        std::memcpy(&tail, p + 8 * words, n - 8 * words);
        h_ = mix64(h_ ^ tail ^ (uint64_t(n) << 56));
    }
    template <typename T>
    void value(const T &v) { bytes(&v, sizeof(T)); }
    template <typename T>
    void vector(const std::vector<T> &v) {
        value(v.size());
        if (!v.empty()) bytes(v.data(), v.size() * sizeof(T));
    }
    void string(const std::string &s) {
        value(s.size());
        bytes(s.data(), s.size());
    }
    uint64_t digest() const { return mix64(h_); }

  private:
    uint64_t h_ = 0x243f6a8885a308d3ull;
};

}  // namespace lvox
