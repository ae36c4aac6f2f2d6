// A hash of everything in a runtime::State that the next step reads or a caller sees: the time,
// the simulation surface, every model's node positions and velocities, the MM-Model's centerline
// (positions, velocities, DAL pool, mode) and its local displacement. Two states with the same
// hash are, for the simulation, the same state (issue 6: "bit-identical state hashes").
// FNV-1a over the raw bytes, so -0.0 and 0.0, or two NaN payloads, hash differently: exactly
// the "bit-identical" the issue asks for.
#pragma once

#include <cstdint>
#include <cstring>

#include "runtime/state.h"

namespace vessel::reliability {

class StateHasher {
 public:
  void bytes(const void* data, size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) {
      hash_ ^= p[i];
      hash_ *= 1099511628211ull;
    }
  }
  template <typename T>
  void value(const T& v) { bytes(&v, sizeof v); }
  template <typename Derived>
  void matrix(const Eigen::DenseBase<Derived>& m) {
    const int64_t shape[2] = {int64_t(m.rows()), int64_t(m.cols())};
    bytes(shape, sizeof shape);
    for (Eigen::Index i = 0; i < m.rows(); ++i)
      for (Eigen::Index j = 0; j < m.cols(); ++j) value(m(i, j));
  }
  uint64_t hash() const { return hash_; }

 private:
  uint64_t hash_ = 1469598103934665603ull;
};

inline void hash_mass_spring(StateHasher& h, const runtime::MassSpringState& s) {
  h.matrix(s.position);
  h.matrix(s.velocity);
  h.value(s.asleep);
}

inline uint64_t state_hash(const runtime::State& state) {
  StateHasher h;
  h.value(state.time);
  h.value(static_cast<uint8_t>(state.last_model));
  h.matrix(state.surface);
  hash_mass_spring(h, state.surface_ms);
  hash_mass_spring(h, state.volume_ms);
  hash_mass_spring(h, state.mm_local);
  h.matrix(state.mm.position);
  h.matrix(state.mm.velocity);
  h.matrix(state.mm.node_inv_mass);
  h.value(state.mm.dal_active);
  h.matrix(state.mm.dal_direction);
  h.value(state.mm.ndal_spring);
  h.value(state.mm.global_mode);
  h.matrix(state.mm.surface_base);
  return h.hash();
}

}  // namespace vessel::reliability
