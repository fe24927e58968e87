// `taut bench --peer bullet`: Bullet's soft body (Debian libbullet-dev, single precision) on
// bench_cloth's sheet, timed in the same process as taut, so the ratio is measured here rather
// than quoted. Built only when CMake finds Bullet (TAUT_HAS_BULLET).
//
// The same problem as scenes/bench_cloth.json: a 10 m x 10 m sheet of N x N particles, 10 kg,
// horizontal, held at the two corners at z = +5, gravity -9.81, h = 1/60 s, one step per frame,
// 5 position iterations, inextensible links (k_LST = 1) on the grid edges and one diagonal per
// cell (CreatePatch with diagonals: the same 3 N^2 links as taut's triangle edges), and Bullet's
// bending: distance links between particles two edges apart (generateBendingConstraints(2)).
#include "bullet_peer.hpp"

#include <BulletSoftBody/btSoftBodyHelpers.h>
#include <BulletSoftBody/btSoftBodyRigidBodyCollisionConfiguration.h>
#include <BulletSoftBody/btSoftRigidDynamicsWorld.h>
#include <btBulletDynamicsCommon.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

namespace taut_cli {

PeerResult run_bullet_cloth(int n, int frames, int warmup) {
  btSoftBodyRigidBodyCollisionConfiguration configuration;
  btCollisionDispatcher dispatcher(&configuration);
  btDbvtBroadphase broadphase;
  btSequentialImpulseConstraintSolver solver;
  btSoftRigidDynamicsWorld world(&dispatcher, &broadphase, &solver, &configuration);
  world.setGravity(btVector3(0, -9.81f, 0));
  btSoftBodyWorldInfo& info = world.getWorldInfo();
  info.m_gravity = btVector3(0, -9.81f, 0);
  info.air_density = 0;
  info.m_sparsesdf.Initialize();

  const btScalar half = 5;
  // Fixed corners: 4 = corner01, 8 = corner11 (the z = +5 edge's ends).
  btSoftBody* cloth = btSoftBodyHelpers::CreatePatch(info, btVector3(-half, 0, -half), btVector3(half, 0, -half),
                                                     btVector3(-half, 0, half), btVector3(half, 0, half), n, n, 4 + 8,
                                                     true);
  btSoftBody::Material* stretch = cloth->m_materials[0];
  stretch->m_kLST = 1;
  btSoftBody::Material* bend = cloth->appendMaterial();
  bend->m_kLST = 1;
  cloth->generateBendingConstraints(2, bend);
  cloth->m_cfg.piterations = 5;
  cloth->m_cfg.viterations = 0;
  cloth->m_cfg.kDP = 0;  // no damping, as the scene
  cloth->m_cfg.collisions = 0;
  cloth->setTotalMass(10, true);  // 0.1 kg/m^2 over 100 m^2, lumped by face area
  // setTotalMass rescales every node, the fixed corners' zero masses too: fix them again.
  cloth->setMass((n - 1) * n, 0);
  cloth->setMass(n * n - 1, 0);
  world.addSoftBody(cloth);

  PeerResult r;
  r.particles = std::size_t(cloth->m_nodes.size());
  r.links = std::size_t(cloth->m_links.size());
  std::vector<double> ms;
  const btScalar dt = btScalar(1.0 / 60.0);
  for (int f = 1; f <= frames; ++f) {
    const auto t0 = std::chrono::steady_clock::now();
    world.stepSimulation(dt, 0);  // maxSubSteps 0: exactly one step of dt
    const auto t1 = std::chrono::steady_clock::now();
    if (f > warmup) ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
  }
  std::sort(ms.begin(), ms.end());
  r.ms_per_step = ms.empty() ? 0 : ms[ms.size() / 2];
  r.ms_per_step_min = ms.empty() ? 0 : ms.front();
  r.ms_per_step_max = ms.empty() ? 0 : ms.back();
  // Mean relative stretch of the grid links (the first 3 (n-1)^2 + 2 (n-1) links are the
  // patch's edges and diagonals; bending links are appended after them).
  const int grid_links = 2 * n * (n - 1) + (n - 1) * (n - 1);
  double strain = 0;
  bool finite = true;
  for (int i = 0; i < grid_links && i < cloth->m_links.size(); ++i) {
    const btSoftBody::Link& l = cloth->m_links[i];
    const double length = (l.m_n[0]->m_x - l.m_n[1]->m_x).length();
    finite = finite && std::isfinite(length);
    strain += std::abs(length / l.m_rl - 1);
  }
  r.mean_edge_strain = finite ? strain / grid_links : std::nan("");
  world.removeSoftBody(cloth);
  delete cloth;
  return r;
}

}  // namespace taut_cli
