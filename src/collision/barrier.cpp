// The IPC contact barrier and lagged friction (src/collision/barrier.hpp).
#include "collision/barrier.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>

namespace taut::collision {

namespace {

constexpr Real inf = std::numeric_limits<Real>::infinity();

// (I - n n^T - t t^T) / r: the Hessian of the distance to a line with unit direction t (n ⟂ t);
// without t, to a point.
Mat3 curvature(const Vec3& n, Real r, const Vec3* t = nullptr) {
  Mat3 P = Mat3::Identity() - n * n.transpose();
  if (t) P -= *t * t->transpose();
  return P / r;
}

Mat3 clamp_psd(const Mat3& H) {
  Eigen::SelfAdjointEigenSolver<Mat3> eig(H);
  Vec3 l = eig.eigenvalues();
  if (l.minCoeff() >= 0) return H;
  l = l.cwiseMax(0);
  return eig.eigenvectors() * l.asDiagonal() * eig.eigenvectors().transpose();
}

}  // namespace

Real distance_hessian(const Collider& c, const Vec3& q, const Vec3* side, const ColliderMesh* surface, Vec3& n, Mat3& H) {
  H.setZero();
  switch (c.type) {
    case ColliderType::plane: return signed_distance(c, q, side, inf, n, surface);
    case ColliderType::sphere: {
      const Real sd = signed_distance(c, q, side, inf, n, surface);
      const Real len = sd + c.radius;
      if (len > 0) H = curvature(n, len);
      return sd;
    }
    case ColliderType::capsule: {
      const Real sd = signed_distance(c, q, side, inf, n, surface);
      const Vec3 ab = c.b - c.a;
      const Real ll = ab.squaredNorm();
      const Real t = ll > 0 ? (q - c.a).dot(ab) / ll : 0;
      const Real len = sd + c.radius;
      if (len <= 0) return sd;
      if (t > 0 && t < 1) {
        const Vec3 axis = ab / std::sqrt(ll);
        H = curvature(n, len, &axis);
      } else {
        H = curvature(n, len);
      }
      return sd;
    }
    case ColliderType::box: {
      const Real sd = signed_distance(c, q, side, inf, n, surface);
      if (sd <= 0) return sd;  // inside: the nearest face, flat
      const Vec3 e = (c.rotation.transpose() * (q - c.center)).cwiseAbs() - c.half_size;
      int outside = 0, along = 0;
      for (int k = 0; k < 3; ++k) {
        if (e[k] > 0) ++outside;
        else along = k;
      }
      if (outside == 2) {
        const Vec3 axis = c.rotation.col(along);
        H = curvature(n, sd, &axis);  // about an edge
      } else if (outside == 3) {
        H = curvature(n, sd);  // about a corner
      }
      return sd;
    }
    case ColliderType::mesh: {
      const ColliderMesh& m = surface ? *surface : *c.mesh;
      const Real sd = mesh_signed_distance(m, q, side, inf, n);
      if (!std::isfinite(sd) || sd == 0) return sd;
      // The closest feature: flat on a face; about an edge's line or a vertex otherwise. The
      // signed distance's Hessian is sign * (the distance's), i.e. the curvature over sd.
      const MeshPoint p = nearest_point(m, q, sd * sd * (1 + 1e-12) + 1e-300);
      if (p.triangle < 0) return sd;
      const auto& t = m.triangles[std::size_t(p.triangle)];
      const Vec3 &a = m.vertices[std::size_t(t[0])], &b = m.vertices[std::size_t(t[1])], &v = m.vertices[std::size_t(t[2])];
      const TriangleFeature f = closest_point_on_triangle(q, a, b, v).feature;
      switch (f) {
        case TriangleFeature::face: break;
        case TriangleFeature::edge01: { const Vec3 axis = (b - a).normalized(); H = curvature(n, sd, &axis); break; }
        case TriangleFeature::edge12: { const Vec3 axis = (v - b).normalized(); H = curvature(n, sd, &axis); break; }
        case TriangleFeature::edge20: { const Vec3 axis = (a - v).normalized(); H = curvature(n, sd, &axis); break; }
        default: H = curvature(n, sd);
      }
      return sd;
    }
  }
  return signed_distance(c, q, side, inf, n, surface);
}

Real time_of_impact(const Collider& c, const Vec3& q, const Vec3& p, Real level, const Vec3* side,
                    const ColliderMesh* surface) {
  const Real pp = p.squaredNorm();
  if (pp == 0) return 1;
  Vec3 n;
  switch (c.type) {
    case ColliderType::plane: {
      const Real sd = signed_distance(c, q, n);
      const Real rate = p.dot(c.normal);
      if (rate >= 0) return 1;
      return std::clamp((sd - level) / -rate, Real(0), Real(1));
    }
    case ColliderType::sphere: {
      // |q + t p - center| = radius + level: the first root of a t^2 + 2 b t + k = 0.
      const Vec3 w = q - c.center;
      const Real R = c.radius + level;
      const Real b = p.dot(w), k = w.squaredNorm() - R * R;
      if (k <= 0) return 0;
      if (b >= 0) return 1;
      const Real disc = b * b - pp * k;
      if (disc < 0) return 1;
      const Real t = k / (-b + std::sqrt(disc));  // = (-b - sqrt(disc)) / a, without cancellation
      return std::clamp(t, Real(0), Real(1));
    }
    default: break;
  }
  // Conservative advancement: |grad sd| = 1, so moving by gap / |p| cannot cross the level.
  const Real speed = std::sqrt(pp);
  Real t = 0;
  Real gap0 = -1;
  for (int k = 0; k < 200; ++k) {
    const Real gap = signed_distance(c, q + t * p, side, inf, n, surface) - level;
    if (gap0 < 0) gap0 = gap;
    if (!(gap > 0)) return t;
    if (gap <= Real(0.01) * gap0) return t;
    t += gap / speed;
    if (t >= 1) return 1;
  }
  return t;
}

Real pair_distance(const BarrierPair& pair, const Collider& c, const ColliderPose& pose, const Vec3& x, Vec3& normal) {
  const Vec3 q = defined_position(c, pose, x);
  const Real d = signed_distance(c, q, &pair.anchor, inf, normal, pose_surface(pose)) - c.margin;
  if (pose.moving) normal = pose.rotation * normal;
  return d;
}

BarrierPair lag_pair(Index particle, std::uint32_t collider, const Collider& c, const ColliderPose& pose, Real kappa,
                     Real dhat, const Vec3& x_start, Real& d0) {
  BarrierPair pair{particle, collider, kappa, 0, Vec3::UnitY(), Vec3::Zero()};
  const Vec3 q0 = defined_position(c, pose, x_start);
  pair.anchor = pose.moving ? to_defined_pose(c, pose.start_rotation, pose.start_translation, x_start) : x_start;
  if (pose.deformed) pair.anchor += surface_motion(*pose.deformed, q0);
  d0 = signed_distance(c, q0, &pair.anchor, inf, pair.normal, pose_surface(pose)) - c.margin;
  // The normal force at x_n (a start inside is moved out to dhat / 2 before the solve).
  const Real d = d0 > 0 ? d0 : dhat / 2;
  pair.mu_lambda = c.friction > 0 ? c.friction * -kappa * barrier(d, dhat).db : 0;
  return pair;
}

Real pair_terms(const BarrierPair& pair, const Collider& c, const ColliderPose& pose, Real dhat, Real slip,
                const Vec3& x, Vec3* grad, Mat3* hess, bool psd) {
  const Vec3 q = defined_position(c, pose, x);
  const ColliderMesh* surface = pose_surface(pose);
  Vec3 gq = Vec3::Zero();
  Mat3 Hq = Mat3::Zero();
  Real energy = 0;
  // Barrier: a mesh query may stop beyond the margin + dhat (it is inactive there).
  Vec3 n;
  Mat3 Hd;
  Real sd = signed_distance(c, q, &pair.anchor, c.margin + dhat, n, surface);
  if (sd - c.margin < dhat) {
    if (hess) sd = distance_hessian(c, q, &pair.anchor, surface, n, Hd);
    const BarrierTerms b = barrier(sd - c.margin, dhat);
    energy += pair.kappa * b.b;
    if (!std::isfinite(energy)) {  // at or inside the surface: no finite derivatives
      if (grad) grad->setZero();
      if (hess) hess->setZero();
      return energy;
    }
    gq += pair.kappa * b.db * n;
    if (hess) {
      Mat3 Hb = pair.kappa * (b.d2b * n * n.transpose() + b.db * Hd);
      Hq += psd ? clamp_psd(Hb) : Hb;
    }
  }
  // Lagged friction on the slip u = P (q - anchor) (PSD as it stands, IPC sec. 5.2).
  if (pair.mu_lambda > 0) {
    const Vec3& m = pair.normal;
    const Vec3 r = q - pair.anchor;
    const Vec3 u = r - r.dot(m) * m;
    const Real y = u.norm();
    energy += pair.mu_lambda * friction_f0(y, slip);
    const Real phi = friction_f1_over_y(y, slip);
    gq += pair.mu_lambda * phi * u;
    if (hess) {
      const Mat3 P = Mat3::Identity() - m * m.transpose();
      Mat3 Hu = phi * Mat3::Identity();
      if (y > 0) Hu -= (y >= slip ? 1 / (y * y * y) : 1 / (slip * slip * y)) * u * u.transpose();
      Hq += pair.mu_lambda * P * Hu * P;
    }
  }
  if (pose.moving) {
    if (grad) *grad = pose.rotation * gq;
    if (hess) *hess = pose.rotation * Hq * pose.rotation.transpose();
  } else {
    if (grad) *grad = gq;
    if (hess) *hess = Hq;
  }
  return energy;
}

SurfaceBarrierPair lag_surface_pair(const SurfaceContact& contact, Real thickness, Real kappa, Real mu,
                                    const std::array<Vec3, 4>& start, Real& d0) {
  SurfaceBarrierPair pair{contact.particles, contact.kind, contact.distance - thickness, kappa, 0, {}, Vec3::UnitY()};
  Vec3 r = Vec3::Zero();
  if (contact.kind == SurfaceContactKind::vertex_triangle)
    pair.coefficients = vertex_triangle_coefficients(closest_point_triangle_weights(start[0], start[1], start[2], start[3]));
  else {
    const auto [s, t] = closest_segment_parameters(start[0], start[1], start[2], start[3]);
    pair.coefficients = edge_edge_coefficients(s, t);
  }
  for (std::size_t k = 0; k < 4; ++k) r += pair.coefficients[k] * start[k];
  const Real len = r.norm();
  if (len > 0) pair.normal = r / len;
  d0 = len - pair.radius;
  if (mu > 0 && d0 > 0) pair.mu_lambda = mu * -kappa * barrier(d0, thickness).db;
  return pair;
}

Real surface_pair_terms(const SurfaceBarrierPair& pair, Real dhat, Real slip, const std::array<Vec3, 4>& x,
                        const std::array<Vec3, 4>& start, Vec12* grad, Mat12* hess, bool psd) {
  if (grad) grad->setZero();
  if (hess) hess->setZero();
  Real energy = 0;
  // Barrier: the cheap distance first; derivatives only where it acts.
  const Real d = surface_pair_distance(pair, x);
  if (d < dhat) {
    const BarrierTerms b = barrier(d, dhat);
    energy += pair.kappa * b.b;
    if (!std::isfinite(energy)) return energy;  // touching: no finite derivatives
    if (grad) {
      Vec12 gd;
      Mat12 Hd;
      surface_pair_distance(pair, x, &gd, hess ? &Hd : nullptr);
      *grad += pair.kappa * b.db * gd;
      if (hess) {
        Mat12 Hb = pair.kappa * (b.d2b * gd * gd.transpose() + b.db * Hd);
        if (psd) {
          Eigen::SelfAdjointEigenSolver<Mat12> eig(Hb);
          if (eig.eigenvalues().minCoeff() < 0)
            Hb = eig.eigenvectors() * eig.eigenvalues().cwiseMax(0).asDiagonal() * eig.eigenvectors().transpose();
        }
        *hess += Hb;
      }
    }
  }
  // Lagged friction on u = P sum_k c_k (x_k - x_n,k): grad_k = c_k mu lambda f1(y)/y u,
  // Hessian blocks c_a c_b mu lambda P Hu P (PSD, as for colliders).
  if (pair.mu_lambda > 0) {
    const Vec3& n = pair.normal;
    Vec3 r = Vec3::Zero();
    for (std::size_t k = 0; k < 4; ++k) r += pair.coefficients[k] * (x[k] - start[k]);
    const Vec3 u = r - r.dot(n) * n;
    const Real y = u.norm();
    energy += pair.mu_lambda * friction_f0(y, slip);
    const Real phi = friction_f1_over_y(y, slip);
    if (grad)
      for (int k = 0; k < 4; ++k) grad->segment<3>(3 * k) += pair.coefficients[std::size_t(k)] * pair.mu_lambda * phi * u;
    if (hess) {
      const Mat3 P = Mat3::Identity() - n * n.transpose();
      Mat3 Hu = phi * Mat3::Identity();
      if (y > 0) Hu -= (y >= slip ? 1 / (y * y * y) : 1 / (slip * slip * y)) * u * u.transpose();
      const Mat3 K = pair.mu_lambda * P * Hu * P;
      for (int a = 0; a < 4; ++a)
        for (int b = 0; b < 4; ++b)
          hess->block<3, 3>(3 * a, 3 * b) += (pair.coefficients[std::size_t(a)] * pair.coefficients[std::size_t(b)]) * K;
    }
  }
  return energy;
}

Real surface_pair_vertex_terms(const SurfaceBarrierPair& pair, Real dhat, Real slip, const std::array<Vec3, 4>& x,
                               const std::array<Vec3, 4>& start, int slot, Vec3* grad, Mat3* hess) {
  if (grad) grad->setZero();
  if (hess) hess->setZero();
  const auto a = std::size_t(slot);
  Real energy = 0;
  // Barrier: as surface_pair_terms, d = sqrt(q) - radius with q the squared distance, so
  // grad_a d = grad_a q / (2 sqrt q) and H_aa d = H_aa q / (2 sqrt q) - grad_a q grad_a q^T / (4 q^1.5).
  const Real d = surface_pair_distance(pair, x);
  if (d < dhat) {
    const BarrierTerms b = barrier(d, dhat);
    energy += pair.kappa * b.b;
    if (!std::isfinite(energy)) return energy;  // touching: no finite derivatives
    if (grad) {
      Vec12 gq;
      Mat12 Hq;
      const Real q = pair.kind == SurfaceContactKind::vertex_triangle
                         ? point_triangle_distance2_derivatives(x[0], x[1], x[2], x[3], &gq, hess ? &Hq : nullptr)
                         : segment_segment_distance2_derivatives(x[0], x[1], x[2], x[3], &gq, hess ? &Hq : nullptr);
      if (q > 0) {
        const Real r = std::sqrt(q);
        const Vec3 gqa = gq.segment<3>(3 * slot);
        const Vec3 gd = gqa / (2 * r);
        *grad += pair.kappa * b.db * gd;
        if (hess) {
          const Mat3 Hd = Hq.block<3, 3>(3 * slot, 3 * slot) / (2 * r) - gqa * gqa.transpose() / (4 * r * q);
          *hess += pair.kappa * (b.d2b * gd * gd.transpose() + b.db * Hd);
        }
      }
    }
  }
  // Lagged friction (as surface_pair_terms): grad_a = c_a mu lambda f1(y)/y u, block c_a^2 K.
  if (pair.mu_lambda > 0) {
    const Vec3& n = pair.normal;
    Vec3 r = Vec3::Zero();
    for (std::size_t k = 0; k < 4; ++k) r += pair.coefficients[k] * (x[k] - start[k]);
    const Vec3 u = r - r.dot(n) * n;
    const Real y = u.norm();
    energy += pair.mu_lambda * friction_f0(y, slip);
    const Real phi = friction_f1_over_y(y, slip);
    if (grad) *grad += pair.coefficients[a] * pair.mu_lambda * phi * u;
    if (hess) {
      const Mat3 P = Mat3::Identity() - n * n.transpose();
      Mat3 Hu = phi * Mat3::Identity();
      if (y > 0) Hu -= (y >= slip ? 1 / (y * y * y) : 1 / (slip * slip * y)) * u * u.transpose();
      const Mat3 K = pair.mu_lambda * P * Hu * P;
      *hess += (pair.coefficients[a] * pair.coefficients[a]) * K;
    }
  }
  return energy;
}

Real surface_time_of_impact(const SurfaceBarrierPair& pair, const std::array<Vec3, 4>& x,
                            const std::array<Vec3, 4>& dx, Real level) {
  const bool vt = pair.kind == SurfaceContactKind::vertex_triangle;
  const Real la = vt ? dx[0].norm() : std::max(dx[0].norm(), dx[1].norm());
  const Real lb = vt ? std::max({dx[1].norm(), dx[2].norm(), dx[3].norm()}) : std::max(dx[2].norm(), dx[3].norm());
  const Real speed = la + lb;
  if (speed == 0) return 1;
  Real t = 0, gap0 = -1;
  std::array<Vec3, 4> p;
  for (int it = 0; it < 200; ++it) {
    for (std::size_t k = 0; k < 4; ++k) p[k] = x[k] + t * dx[k];
    const Real gap = surface_pair_distance(pair, p) - level;
    if (gap0 < 0) gap0 = gap;
    if (!(gap > 0) || gap <= Real(0.01) * gap0) return t;
    t += gap / speed;
    if (t >= 1) return 1;
  }
  return t;
}

}  // namespace taut::collision
