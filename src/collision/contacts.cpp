#include "collision/contacts.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <memory>

namespace taut::collision {

void pose_at(const Model& model, const Collider& c, Real t, Mat3& rotation, Vec3& translation) {
  if (c.motion < 0) {
    rotation.setIdentity();
    translation.setZero();
    return;
  }
  std::array<Real, 4> q;
  model.motions[std::size_t(c.motion)].pose(t, q, translation);
  rotation = Eigen::Quaternion<Real>(q[3], q[0], q[1], q[2]).toRotationMatrix();
}

void mesh_vertices_at(const Collider& c, Real t, std::vector<Vec3>& vertices) {
  const auto& frames = *c.mesh_frames;
  const Real f = std::max(t, Real(0)) * c.fps;
  const std::size_t k = std::size_t(std::floor(f));
  if (k + 1 >= frames.size()) {
    vertices = frames.back();
    return;
  }
  const Real s = f - Real(k);
  const auto& a = frames[k];
  const auto& b = frames[k + 1];
  vertices.resize(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) vertices[i] = (1 - s) * a[i] + s * b[i];
}

Vec3 surface_motion(const DeformedMesh& d, const Vec3& x, Index* hint) {
  const MeshPoint q = nearest_point(d.mesh, x, hinted_bound(d.mesh, x, hint, std::numeric_limits<Real>::infinity()));
  if (q.triangle < 0) return Vec3::Zero();
  if (hint) *hint = q.triangle;
  const auto& t = d.mesh.triangles[std::size_t(q.triangle)];
  const Vec3 b = barycentric(q.point, d.mesh.vertices[std::size_t(t[0])], d.mesh.vertices[std::size_t(t[1])],
                             d.mesh.vertices[std::size_t(t[2])]);
  Vec3 m = Vec3::Zero();
  for (int k = 0; k < 3; ++k) {
    const std::size_t v = std::size_t(t[std::size_t(k)]);
    m += b[k] * (d.mesh.vertices[v] - d.start_vertices[v]);
  }
  return m;
}

void collide(const Model& model, const std::vector<Vec3>& start, const std::vector<Vec3>& predicted, Real t_end,
             Real h, std::vector<ColliderPose>& poses, std::vector<Contact>& contacts, Real extra_reach, int threads,
             std::vector<std::vector<Contact>>* parts, std::vector<Index>* nearest,
             std::vector<ClearanceBound>* clearance, std::vector<Index>* nearby,
             std::vector<std::vector<Index>>* nearby_parts, const std::vector<Contact>* previous,
             const std::vector<Index>* previous_nearby) {
  contacts.clear();
  poses.resize(model.colliders.size());
  if (model.colliders.empty()) return;
  for (std::size_t c = 0; c < model.colliders.size(); ++c) {
    const Collider& k = model.colliders[c];
    ColliderPose& p = poses[c];
    p.moving = k.motion >= 0;
    if (p.moving) {
      pose_at(model, k, t_end - h, p.start_rotation, p.start_translation);
      pose_at(model, k, t_end, p.rotation, p.translation);
    }
    if (!k.mesh_frames) {
      p.deformed.reset();
      continue;
    }
    // Made at the first step (or for another model), refitted in place afterwards.
    if (!p.deformed || p.deformed->source != k.mesh.get())
      p.deformed = std::make_shared<DeformedMesh>(DeformedMesh{k.mesh.get(), *k.mesh, {}});
    mesh_vertices_at(k, t_end - h, p.deformed->start_vertices);
    mesh_vertices_at(k, t_end, p.deformed->mesh.vertices);
    refit(p.deformed->mesh);
  }
  const std::size_t nc = model.colliders.size();
  if (nearest && nearest->size() != predicted.size() * nc) nearest->assign(predicted.size() * nc, -1);
  if (clearance && clearance->size() != predicted.size() * nc) clearance->assign(predicted.size() * nc, ClearanceBound{});
  // Whether a closed rigid mesh's last distance (bound: at least its clearance at its `at`, less
  // how far y is from there) leaves y beyond `beyond` (margin + reach + sweep), with room for the
  // round-off of the distances: then the search would find d - margin > reach, no candidate.
  auto provably_beyond = [](const ClearanceBound& bound, const Vec3& y, Real beyond) {
    if (!(bound.clearance > beyond)) return false;
    const Real moved = (y - bound.at).norm();
    const Real round_off = Real(1e-9) * (bound.clearance + moved + beyond) + Real(1e-12) * y.cwiseAbs().maxCoeff();
    return bound.clearance - moved > beyond + round_off;
  };
  // The bound a search leaves: its distance, or, where it stopped at the bounding box (infinity:
  // the mesh lies farther than `beyond`), the box's distance.
  auto searched = [](ClearanceBound* bound, const ColliderMesh& mesh, const Vec3& y, Real raw) {
    if (bound) *bound = {y, std::isfinite(raw) ? raw : bounding_box_distance(mesh, y)};
  };
  // The last substep's nearby triangles of (particle i, collider c) where they cover y (in the
  // collider's defined pose): the nearest triangle to y is among them (count 0: none).
  const bool reuse = previous && previous_nearby && !previous->empty();
  auto kept_nearby = [&](std::size_t i, std::size_t c, const Vec3& y) {
    NearbyTriangles near;
    if (!reuse) return near;
    const auto it = std::lower_bound(previous->begin(), previous->end(), std::pair(Index(i), std::uint32_t(c)),
                                     [](const Contact& a, const std::pair<Index, std::uint32_t>& b) {
                                       return a.particle < b.first || (a.particle == b.first && a.collider < b.second);
                                     });
    if (it == previous->end() || it->particle != Index(i) || it->collider != c || it->nearby_count == 0) return near;
    near = {previous_nearby->data() + it->nearby_first, it->nearby_count, it->nearby_center,
            nearby_reach(model.colliders[c])};
    if (!near.covers(y)) near.count = 0;
    return near;
  };
  // Particle i's candidates, in collider order, onto `out`, and their nearby triangles onto
  // `near_out` (Contact::nearby_first, relative to it).
  auto list = [&](std::size_t i, std::vector<Contact>& out, std::vector<Index>* near_out) {
    if (model.inverse_mass[i] == 0) return;
    const Real reach = (predicted[i] - start[i]).norm() + model.longest_rest_edge + extra_reach;
    for (std::size_t c = 0; c < model.colliders.size(); ++c) {
      const Collider& k = model.colliders[c];
      const ColliderPose& p = poses[c];
      Index* hint = nearest && k.type == ColliderType::mesh ? &(*nearest)[i * nc + c] : nullptr;
      ClearanceBound* bound = clearance && k.type == ColliderType::mesh && k.mesh->closed && !p.deformed
                                  ? &(*clearance)[i * nc + c] : nullptr;
      Vec3 n, at = predicted[i];  // at: y where the collider's distance is measured
      Real d, raw;
      // A rigid mesh's search gathers the triangles near y on its way (NearbyGather), kept below
      // where the contact is near the surface.
      const Real rho = nearby_reach(k);
      const bool nearby_wanted = near_out && k.type == ColliderType::mesh && !p.deformed && rho > 0;
      const std::size_t mark = near_out ? near_out->size() : 0;
      NearbyGather gather{2 * rho, near_out};
      NearbyGather* gathering = nearby_wanted ? &gather : nullptr;
      // The last substep's triangles where they still cover y: searched alone, no gathering.
      NearbyTriangles kept;
      auto keep_or_gather = [&](const Vec3& y) {
        if (nearby_wanted) kept = kept_nearby(i, c, y);
        if (kept.count > 0) gathering = nullptr;
      };
      if (p.deformed) {
        // The surface's own motion at the particle, as for a rigid sweep below.
        const Vec3 y = p.moving ? to_defined_pose(k, p.rotation, p.translation, predicted[i]) : predicted[i];
        const Vec3 x0 = p.moving ? to_defined_pose(k, p.start_rotation, p.start_translation, start[i]) : start[i];
        const Real sweep = surface_motion(*p.deformed, y, hint).norm() +
                           (p.moving ? (y - to_defined_pose(k, p.start_rotation, p.start_translation, predicted[i])).norm() : 0);
        raw = signed_distance(k, y, &x0, k.margin + reach + sweep, n, &p.deformed->mesh, hint);
        d = raw - sweep;
      } else if (!p.moving) {
        if (bound && provably_beyond(*bound, predicted[i], k.margin + reach)) continue;
        keep_or_gather(predicted[i]);
        d = raw = signed_distance(k, predicted[i], &start[i], k.margin + reach, n, nullptr, hint,
                                  kept.count > 0 ? &kept : nullptr, gathering);
        if (bound) searched(bound, *k.mesh, predicted[i], raw);
      } else {
        const Vec3 y = to_defined_pose(k, p.rotation, p.translation, predicted[i]);
        const Vec3 x0 = to_defined_pose(k, p.start_rotation, p.start_translation, start[i]);
        const Real sweep = (y - to_defined_pose(k, p.start_rotation, p.start_translation, predicted[i])).norm();
        at = y;
        if (bound && provably_beyond(*bound, y, k.margin + reach + sweep)) continue;
        keep_or_gather(y);
        raw = signed_distance(k, y, &x0, k.margin + reach + sweep, n, nullptr, hint, kept.count > 0 ? &kept : nullptr,
                              gathering);
        if (bound) searched(bound, *k.mesh, y, raw);
        d = raw - sweep;
      }
      // The clearance at y (Contact::clearance): the signed distance the solve measures, where
      // that is 1-Lipschitz (not an open shell's).
      const bool lipschitz = k.type != ColliderType::mesh || k.mesh->closed;
      // A rigid mesh's triangles within |d(y)| + 2 rho of y (nearby_radius), where the solve
      // will search and the next substep's search may: for every contact but those deeper
      // inside than the margin and 2 rho (there the hierarchy searches: few, and their lists
      // would be long).
      const bool listed = d - k.margin <= reach;
      const bool near = listed && nearby_wanted && raw >= -(k.margin + 2 * rho);
      if (near && kept.count > 0) near_out->insert(near_out->end(), kept.triangles, kept.triangles + kept.count);
      else if (near && !gather.gathered) nearby_triangles(*k.mesh, at, nearby_radius(std::abs(raw), 2 * rho, at), *near_out);
      if (!near && near_out) near_out->resize(mark);  // what the search gathered, unused
      if (!listed) continue;
      out.push_back({Index(i), std::uint32_t(c), hint ? *hint : Index(-1),
                     lipschitz ? raw : -std::numeric_limits<Real>::infinity()});
      if (near) {
        out.back().nearby_first = std::uint32_t(mark);
        out.back().nearby_count = std::uint32_t(near_out->size() - mark);
        out.back().nearby_center = kept.count > 0 ? kept.center : at;
      }
    }
  };
  const std::size_t n = predicted.size();
  // A mesh query costs ~1 us, a shape's ~10 ns: below a couple of thousand particles the
  // threads' start costs more than they save.
  if (nearby) nearby->clear();
  const int part_count = parts && threads > 1 && n >= 2048 ? 4 * threads : 1;
  if (part_count == 1) {
    for (std::size_t i = 0; i < n; ++i) list(i, contacts, nearby);
    if (nearby && nearby->capacity() < nearby->size() + nearby->size() / 2) nearby->reserve(2 * nearby->size());
    return;
  }
  // More parts than threads, taken as threads come free: the particles near a mesh cost far
  // more than the others, and they lie together.
  parts->resize(std::size_t(part_count));
  if (nearby && nearby_parts) nearby_parts->resize(std::size_t(part_count));
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
  for (int t = 0; t < part_count; ++t) {
    std::vector<Contact>& out = (*parts)[std::size_t(t)];
    std::vector<Index>* near_out = nearby && nearby_parts ? &(*nearby_parts)[std::size_t(t)] : nullptr;
    const std::size_t i0 = n * std::size_t(t) / std::size_t(part_count), i1 = n * std::size_t(t + 1) / std::size_t(part_count);
    out.clear();
    out.reserve((i1 - i0) * model.colliders.size());  // room for every pair: no allocation after the first step
    if (near_out) near_out->clear();
    for (std::size_t i = i0; i < i1; ++i) list(i, out, near_out);
    if (near_out && near_out->capacity() < near_out->size() + near_out->size() / 2) near_out->reserve(2 * near_out->size());
  }
  std::size_t total = 0, total_near = 0;
  for (const auto& p : *parts) total += p.size();
  if (contacts.capacity() < total) contacts.reserve(total + total / 2);
  if (nearby && nearby_parts) {
    for (const auto& p : *nearby_parts) total_near += p.size();
    if (nearby->capacity() < total_near + total_near / 2) nearby->reserve(2 * total_near);
  }
  for (int t = 0; t < part_count; ++t) {
    const auto& p = (*parts)[std::size_t(t)];
    const std::size_t first = contacts.size();
    contacts.insert(contacts.end(), p.begin(), p.end());
    if (!nearby || !nearby_parts) continue;
    // The part's nearby triangles after those of the parts before it.
    const auto offset = std::uint32_t(nearby->size());
    for (std::size_t k = first; k < contacts.size(); ++k)
      if (contacts[k].nearby_count > 0) contacts[k].nearby_first += offset;
    const auto& q = (*nearby_parts)[std::size_t(t)];
    nearby->insert(nearby->end(), q.begin(), q.end());
  }
}

Real max_penetration(const Model& model, const std::vector<Vec3>& position, Real t) {
  Real worst = 0;
  for (const Collider& c : model.colliders) {
    Mat3 R;
    Vec3 T;
    pose_at(model, c, t, R, T);
    // A deforming mesh at time t (the diagnostics run outside the step: this may allocate).
    std::unique_ptr<ColliderMesh> surface;
    if (c.mesh_frames) {
      surface = std::make_unique<ColliderMesh>(*c.mesh);
      mesh_vertices_at(c, t, surface->vertices);
      refit(*surface);
    }
    for (std::size_t i = 0; i < position.size(); ++i) {
      if (model.inverse_mass[i] == 0) continue;
      Vec3 n;
      // Only penetration matters: a mesh query may stop at the margin.
      const Vec3 x = c.motion < 0 ? position[i] : to_defined_pose(c, R, T, position[i]);
      worst = std::max(worst, c.margin - signed_distance(c, x, nullptr, c.margin, n, surface.get()));
    }
  }
  return worst;
}

}  // namespace taut::collision
