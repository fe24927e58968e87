#pragma once
// Bullet's soft body on bench_cloth (bullet_peer.cpp); present when TAUT_HAS_BULLET.
#include <cstddef>

namespace taut_cli {

struct PeerResult {
  std::size_t particles = 0, links = 0;
  double ms_per_step = 0, ms_per_step_min = 0, ms_per_step_max = 0;  // median, min, max
  double mean_edge_strain = 0;  // grid links only, after the last step
};

/// bench_cloth's N x N sheet in Bullet: `frames` steps, the first `warmup` not timed.
PeerResult run_bullet_cloth(int n, int frames, int warmup);

}  // namespace taut_cli
