// Counter-seeded PCG32 random numbers: every pixel and pass gets its own stream, so an image
// depends on the seed only, never on the thread count or the order in which tiles run.
#pragma once

#include <cstdint>

namespace lvox {

// SplitMix64 finaliser: turns structured counters (seed, pixel, pass) into well-mixed bits.
inline uint64_t mix64(uint64_t z) {
    z += 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

class PCG32 {
  public:
    PCG32(uint64_t seed, uint64_t stream) { set_sequence(seed, stream); }

    void set_sequence(uint64_t seed, uint64_t stream) {
        state_ = 0u;
        inc_ = (stream << 1u) | 1u;
        next_u32();
        state_ += seed;
        next_u32();
    }

    uint32_t next_u32() {
        uint64_t old = state_;
        state_ = old * 6364136223846793005ull + inc_;
        uint32_t xorshifted = uint32_t(((old >> 18u) ^ old) >> 27u);
        uint32_t rot = uint32_t(old >> 59u);
        return (xorshifted >> rot) | (xorshifted << ((~rot + 1u) & 31));
    }

    // Uniform float in [0, 1): 24 random mantissa bits, so 1.0 is never returned.
    float next_float() { return float(next_u32() >> 8) * 0x1p-24f; }
    // Uniform double in [0, 1) with 53 random bits (for choices among millions of items).
    double next_double() {
        uint64_t hi = next_u32() >> 5, lo = next_u32() >> 6;  // 27 + 26 bits
        return double((hi << 26) | lo) * 0x1p-53;
    }

  private:
    uint64_t state_ = 0, inc_ = 1;
};

// The generator for one pixel of one render pass.
inline PCG32 pixel_rng(uint64_t seed, uint64_t pixel_index, uint64_t pass = 0) {
    return PCG32(mix64(seed ^ mix64(pass + 0x51ed270b2736ull)), mix64(pixel_index));
}

}  // namespace lvox
