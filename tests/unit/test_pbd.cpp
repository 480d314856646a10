// The solver's constraint math on its own: each projection against what it
// must do by construction (finite-difference gradients, Coulomb's law,
// rotation recovery).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "solver/pbd.h"
#include "solver/shapes.h"

using namespace arsim;
using namespace arsim::solver;

namespace {
Mat3 rotation_about(Vec3 axis, float angle) { return quat_to_mat(quat_axis_angle(normalized(axis), angle)); }
float max_abs_diff(const Mat3& a, const Mat3& b) {
  float m = 0;
  for (int i = 0; i < 9; ++i) m = std::fmax(m, std::fabs(a.m[i] - b.m[i]));
  return m;
}
}  // namespace

TEST(Pbd, FrictionSticksBelowStaticLimitAndSlidesAbove) {
  const Vec3 n{0, 1, 0};
  // Tangential motion 1 mm with 10 mm penetration: mu_s = 0.35 holds it.
  Vec3 c = friction_correction(Vec3{0.001f, -0.002f, 0}, n, 0.01f, 0.35f, 0.3f);
  EXPECT_NEAR(c.x, 0.001f, 1e-7f);
  EXPECT_NEAR(c.y, 0.0f, 1e-7f);  // the normal part is not friction's business
  // 10 mm of tangential motion exceeds 0.35 * 10 mm: reduced by mu_k * depth.
  c = friction_correction(Vec3{0.01f, 0, 0}, n, 0.01f, 0.35f, 0.3f);
  EXPECT_NEAR(c.x, 0.003f, 1e-7f);
}

// A solid ball of mass 1 and radius 1 (I = 2/5) sliding at 1 m/s without
// spin on a floor: friction at its lowest point is limited by mu times the
// normal impulse, and the impulse that makes it roll, (1 - 5/7) m v, leaves
// it at 5/7 of its speed spinning at v / R: no more, whatever mu.
TEST(Pbd, FrictionImpulseSpinsABallUpToRollingAtFiveSevenths) {
  const Mat3 inv_inertia{{2.5f, 0, 0, 0, 2.5f, 0, 0, 0, 2.5f}};
  const Vec3 v{1, 0, 0}, w{0, 0, 0}, r{0, -1, 0}, n{0, 1, 0};
  Vec3 dv, dw;
  // mu 0.1, normal impulse 0.5: 0.05 of impulse, all of it turning the ball
  // (a ball's support is a point).
  ASSERT_TRUE(contact_friction_impulse(v, w, 1.0f, inv_inertia, r, n, 0.5f, 0.1f, 0.0f, 0.0f, dv, dw));
  EXPECT_NEAR(dv.x, -0.05f, 1e-6f);
  EXPECT_NEAR(dw.z, -0.05f * 2.5f, 1e-6f);  // r x (-0.05 x) = -0.05 z, times 1 / I
  // Enough friction to stop the slip: the rolling state.
  ASSERT_TRUE(contact_friction_impulse(v, w, 1.0f, inv_inertia, r, n, 10.0f, 1.0f, 0.0f, 0.0f, dv, dw));
  EXPECT_NEAR(1.0f + dv.x, 5.0f / 7.0f, 1e-5f);
  EXPECT_NEAR(dw.z, -5.0f / 7.0f, 1e-5f);
  const Vec3 slip = contact_slip(v + dv, w + dw, r, n);
  EXPECT_NEAR(norm(slip), 0.0f, 1e-5f);
  // No normal impulse, no friction.
  EXPECT_FALSE(contact_friction_impulse(v, w, 1.0f, inv_inertia, r, n, 0.0f, 1.0f, 0.0f, 0.0f, dv, dw));
}

// A cube of side 2 and mass 1 (I = 2/3) sliding on its face: the normal
// forces move forward under it and hold the tipping torque as far as its
// face reaches (1 ahead of its centre), i.e. up to mu = support / height = 1.
TEST(Pbd, FrictionImpulseLeavesASlidingCubeUprightBelowMuOne) {
  const Mat3 inv_inertia{{1.5f, 0, 0, 0, 1.5f, 0, 0, 0, 1.5f}};
  const Vec3 v{2, 0, 0}, w{0, 0, 0}, r{0, -1, 0}, n{0, 1, 0};
  Vec3 dv, dw;
  ASSERT_TRUE(contact_friction_impulse(v, w, 1.0f, inv_inertia, r, n, 0.1f, 0.5f, 1.0f, 1.0f, dv, dw));
  EXPECT_NEAR(dv.x, -0.05f, 1e-6f);  // Coulomb's mu * normal impulse / m
  EXPECT_NEAR(norm(dw), 0.0f, 1e-6f);
  // At mu = 2 the face holds half the lever: the rest tips it forward
  // (about -z for motion along +x), by (2 - 1) / 2 of the full torque.
  ASSERT_TRUE(contact_friction_impulse(v, w, 1.0f, inv_inertia, r, n, 0.1f, 2.0f, 1.0f, 1.0f, dv, dw));
  EXPECT_NEAR(dv.x, -0.2f, 1e-6f);
  EXPECT_NEAR(dw.z, -0.2f * 0.5f * 1.5f, 1e-6f);
}

TEST(Pbd, StuckContactsPinABodyUnlessTheyLieOnALine) {
  const float s = 0.01f;  // the lattice spacing
  auto pins = [&](std::initializer_list<Vec3> points, Vec3 n) {
    Vec3 sum{0, 0, 0};
    Mat3 sq{{0, 0, 0, 0, 0, 0, 0, 0, 0}};
    for (const Vec3& q : points) {
      sum += q;
      add_outer_product(sq, q);
    }
    return contacts_pin_the_body(sum, sq, int(points.size()), n, s);
  };
  const Vec3 up{0, 1, 0};
  // Three neighbours in an L: the smaller variance across the normal is s^2 / 9 (above s^2 / 16).
  EXPECT_TRUE(pins({Vec3{0, 0, 0}, Vec3{s, 0, 0}, Vec3{0, 0, s}}, up));
  // A face's 3 x 3 patch, on a floor tilted 10 degrees (the normal tilted with it).
  const float c = std::cos(0.1745f), sn = std::sin(0.1745f);
  EXPECT_TRUE(pins({Vec3{0, 0, 0}, Vec3{s * c, s * sn, 0}, Vec3{2 * s * c, 2 * s * sn, 0}, Vec3{0, 0, s},
                    Vec3{s * c, s * sn, s}, Vec3{2 * s * c, 2 * s * sn, s}, Vec3{0, 0, 2 * s},
                    Vec3{s * c, s * sn, 2 * s}, Vec3{2 * s * c, 2 * s * sn, 2 * s}},
                   Vec3{-sn, c, 0}));
  // An edge (five in a row) leaves the turn about it free; two points too; and
  // a point seen along the normal (a row along n) is no patch.
  EXPECT_FALSE(pins({Vec3{0, 0, 0}, Vec3{s, 0, 0}, Vec3{2 * s, 0, 0}, Vec3{3 * s, 0, 0}, Vec3{4 * s, 0, 0}}, up));
  EXPECT_FALSE(pins({Vec3{0, 0, 0}, Vec3{s, 0, 0}}, up));
  EXPECT_FALSE(pins({Vec3{0, 0, 0}, Vec3{0, s, 0}, Vec3{0, 2 * s, 0}}, up));
}

TEST(Pbd, InverseOfAnInertiaTensorAndOfASingularOne) {
  const Mat3 a{{2, 0.5f, 0, 0.5f, 3, 0.25f, 0, 0.25f, 1}};
  Mat3 inv;
  ASSERT_TRUE(inverse_symmetric(a, inv));
  const Mat3 id = a * inv;
  EXPECT_LT(max_abs_diff(id, mat3_identity()), 1e-5f);
  // A rod along x turns freely about x: no inverse.
  EXPECT_FALSE(inverse_symmetric(Mat3{{0, 0, 0, 0, 1, 0, 0, 0, 1}}, inv));
  // Point masses: 2 kg at x = 1 and 1 kg at (0, 1, 1) about the origin.
  Mat3 points{{0, 0, 0, 0, 0, 0, 0, 0, 0}};
  add_point_inertia(points, Vec3{1, 0, 0}, 2.0f);
  add_point_inertia(points, Vec3{0, 1, 1}, 1.0f);
  EXPECT_LT(max_abs_diff(points, Mat3{{2, 0, 0, 0, 3, -1, 0, -1, 3}}), 1e-6f);
}

TEST(Pbd, RotationVectorOfAQuaternionAndRodriguesTurnAreInverse) {
  const Vec3 axis = normalized(Vec3{1, 2, -2});
  for (float angle : {1e-4f, 0.1f, 1.0f, 3.0f}) {
    const Vec3 r = quat_rotation_vector(quat_axis_angle(axis, angle));
    EXPECT_NEAR(norm(r), angle, 1e-5f * (1.0f + angle));
    EXPECT_NEAR(dot(r, axis), angle, 1e-5f * (1.0f + angle));
    // Turning a point by r is what the quaternion's matrix does.
    const Vec3 q{0.3f, -0.1f, 0.2f};
    const Vec3 expected = quat_to_mat(quat_axis_angle(axis, angle)) * q, turned = rotate_by(r, q);
    EXPECT_NEAR(turned.x, expected.x, 1e-6f);
    EXPECT_NEAR(turned.y, expected.y, 1e-6f);
    EXPECT_NEAR(turned.z, expected.z, 1e-6f);
  }
  // q and -q are one rotation: the shorter way round.
  const Quat q = quat_axis_angle(axis, 0.5f);
  const Vec3 r = quat_rotation_vector(Quat{-q.w, -q.x, -q.y, -q.z});
  EXPECT_NEAR(norm(r), 0.5f, 1e-6f);
  EXPECT_NEAR(norm(quat_rotation_vector(quat_identity())), 0.0f, 1e-9f);
  // The turn between two orientations: b = turn * a.
  const Quat a = quat_axis_angle(normalized(Vec3{0, 0, 1}), 0.7f), b = quat_axis_angle(normalized(Vec3{0, 0, 1}), 0.9f);
  const Vec3 turn = quat_rotation_vector(b * quat_conjugate(a));
  EXPECT_NEAR(turn.z, 0.2f, 1e-6f);
}

TEST(Pbd, AParticleMeetsABallAtItsRadiusAlongTheLineFromItsCentre) {
  const Vec3 c{1, 2, 3};
  Vec3 n;
  float depth = 0;
  // 5 cm ball, 1 cm particle 5.5 cm above the centre: 0.5 cm in.
  ASSERT_TRUE(ball_contact(c + Vec3{0, 0.055f, 0}, c, 0.05f, 0.01f, n, depth));
  EXPECT_NEAR(depth, 0.005f, 1e-6f);
  EXPECT_NEAR(n.y, 1.0f, 1e-6f);
  ASSERT_TRUE(ball_contact(c + Vec3{0.03f, 0, -0.04f}, c, 0.05f, 0.01f, n, depth));
  EXPECT_NEAR(depth, 0.01f, 1e-6f);
  EXPECT_NEAR(n.x, 0.6f, 1e-6f);
  EXPECT_NEAR(n.z, -0.8f, 1e-6f);
  EXPECT_FALSE(ball_contact(c + Vec3{0, 0.0601f, 0}, c, 0.05f, 0.01f, n, depth));
  EXPECT_FALSE(ball_contact(c, c, 0.05f, 0.01f, n, depth));  // at the centre: no way out
}

TEST(Pbd, ContactFrictionIsTheMeanExceptFluidAgainstASolid) {
  const Material rough{0.6f, 0.4f, 500.0f}, smooth{0.2f, 0.1f, 500.0f}, scene{0.8f, 0.7f, 0.0f};
  const Material water{0.0f, 0.0f, 1000.0f}, sticky{0.1f, 0.05f, 1000.0f}, sheet{0.8f, 0.6f, 0.2f};
  // Two solids: the mean of the two.
  ContactFriction f = contact_friction(rough, kPhaseRigid, smooth, kPhaseRigid);
  EXPECT_FLOAT_EQ(f.mu_s, 0.4f);
  EXPECT_FLOAT_EQ(f.mu_k, 0.25f);
  // Fluid (frictionless by default) on a rough solid, either way round: the fluid's own.
  f = contact_friction(water, kPhaseFluid, scene, 0u);
  EXPECT_FLOAT_EQ(f.mu_s, 0.0f);
  EXPECT_FLOAT_EQ(f.mu_k, 0.0f);
  f = contact_friction(Material{0.8f, 0.7f, 500.0f}, kPhaseRigid, sticky, kPhaseFluid);
  EXPECT_FLOAT_EQ(f.mu_s, 0.1f);
  EXPECT_FLOAT_EQ(f.mu_k, 0.05f);
  // Fluid on cloth: the mean, the weave holding water.
  f = contact_friction(water, kPhaseFluid, sheet, kPhaseCloth);
  EXPECT_FLOAT_EQ(f.mu_s, 0.4f);
  EXPECT_FLOAT_EQ(f.mu_k, 0.3f);
}

TEST(Pbd, ContactSplitsPenetrationByInverseMass) {
  Vec3 n;
  float depth;
  // Two particles 1.5 cm apart, contact distance 2 cm; i is three times lighter.
  ASSERT_TRUE(sphere_contact_frame(Vec3{0, 0, 0}, Vec3{0.015f, 0, 0}, 0.02f, n, depth));
  EXPECT_NEAR(n.x, -1.0f, 1e-6f);
  EXPECT_NEAR(depth, 0.005f, 1e-7f);
  const Vec3 c = contact_response(n, depth, Vec3{0, 0, 0}, 3.0f / (3.0f + 1.0f), 0, 0);
  EXPECT_NEAR(c.x, -0.005f * 0.75f, 1e-7f);
  EXPECT_FALSE(sphere_contact_frame(Vec3{0, 0, 0}, Vec3{0.025f, 0, 0}, 0.02f, n, depth));
  EXPECT_FALSE(sphere_contact_frame(Vec3{0, 0, 0}, Vec3{0, 0, 0}, 0.02f, n, depth));  // no direction
}

TEST(Pbd, DistanceConstraintRestoresRestLength) {
  // 3 cm apart, rest 2 cm: equal masses close 5 mm each.
  const Vec3 a{0, 0, 0}, b{0.03f, 0, 0};
  Vec3 ca, cb;
  ASSERT_TRUE(distance_corrections(a, b, 1, 1, 0.02f, 1, ca, cb));
  EXPECT_NEAR(ca.x, 0.005f, 1e-8f);
  EXPECT_NEAR(cb.x, -0.005f, 1e-8f);
  EXPECT_EQ(ca.y, 0.0f);
  EXPECT_EQ(cb.z, 0.0f);
  // i three times lighter (w 3 against 1): it takes 3/4 of the 1 cm, j 1/4.
  ASSERT_TRUE(distance_corrections(a, b, 3, 1, 0.02f, 1, ca, cb));
  EXPECT_NEAR(ca.x, 0.0075f, 1e-8f);
  EXPECT_NEAR(cb.x, -0.0025f, 1e-8f);
  // Half stiffness closes half the gap; compressed (1 cm apart) pushes apart.
  ASSERT_TRUE(distance_corrections(a, b, 1, 1, 0.02f, 0.5f, ca, cb));
  EXPECT_NEAR(ca.x, 0.0025f, 1e-8f);
  ASSERT_TRUE(distance_corrections(a, Vec3{0.01f, 0, 0}, 1, 1, 0.02f, 1, ca, cb));
  EXPECT_NEAR(ca.x, -0.005f, 1e-8f);
  EXPECT_NEAR(cb.x, 0.005f, 1e-8f);
  // A pinned particle (w 0) stays; the other takes the whole correction.
  ASSERT_TRUE(distance_corrections(a, b, 0, 1, 0.02f, 1, ca, cb));
  EXPECT_EQ(ca.x, 0.0f);
  EXPECT_NEAR(cb.x, -0.01f, 1e-8f);
  // No mass, or both at one point: nothing to correct.
  EXPECT_FALSE(distance_corrections(a, b, 0, 0, 0.02f, 1, ca, cb));
  EXPECT_FALSE(distance_corrections(a, a, 1, 1, 0.02f, 1, ca, cb));
}

TEST(Pbd, DihedralGradientsMatchFiniteDifferences) {
  Vec3 x[4] = {{0.1f, 0.9f, 0.2f}, {0.8f, 0.1f, -0.3f}, {0.0f, 0.0f, 0.0f}, {0.9f, 0.7f, 0.1f}};
  float theta;
  Vec3 u[4];
  ASSERT_TRUE(dihedral_angle(x[0], x[1], x[2], x[3], theta, u));
  const float h = 1e-3f;
  for (int v = 0; v < 4; ++v)
    for (int a = 0; a < 3; ++a) {
      Vec3 xp[4], xm[4];
      for (int i = 0; i < 4; ++i) xp[i] = xm[i] = x[i];
      float* cp = &xp[v].x + a;
      float* cm = &xm[v].x + a;
      *cp += h, *cm -= h;
      float tp, tm;
      Vec3 dummy[4];
      ASSERT_TRUE(dihedral_angle(xp[0], xp[1], xp[2], xp[3], tp, dummy));
      ASSERT_TRUE(dihedral_angle(xm[0], xm[1], xm[2], xm[3], tm, dummy));
      const float fd = (tp - tm) / (2 * h);
      EXPECT_NEAR((&u[v].x)[a], fd, 2e-3f) << "vertex " << v << " axis " << a;
    }
}

TEST(Pbd, BendingRestoresTheRestAngle) {
  // A hinge folded by 60 degrees is driven back towards flat (rest 0).
  Vec3 x[4] = {{0, 0, 1}, {std::cos(1.0472f), std::sin(1.0472f), 0.5f}, {0, 0, 0}, {0, 0, 1}};
  x[0] = Vec3{-1, 0, 0.5f};
  x[2] = Vec3{0, 0, 0};
  x[3] = Vec3{0, 0, 1};
  x[1] = Vec3{std::cos(1.0472f), std::sin(1.0472f), 0.5f};
  const float w[4] = {1, 1, 1, 1};
  float theta0;
  Vec3 u[4];
  ASSERT_TRUE(dihedral_angle(x[0], x[1], x[2], x[3], theta0, u));
  for (int it = 0; it < 20; ++it) {
    Vec3 dp[4];
    ASSERT_TRUE(bending_corrections(x, w, 0.0f, 1.0f, dp));
    for (int i = 0; i < 4; ++i) x[i] += dp[i];
  }
  float theta1;
  ASSERT_TRUE(dihedral_angle(x[0], x[1], x[2], x[3], theta1, u));
  EXPECT_GT(std::fabs(theta0), 1.0f);
  EXPECT_LT(std::fabs(theta1), 0.01f);
}

TEST(Pbd, ExtractRotationRecoversRotationOfDeformedShape) {
  const Mat3 R = rotation_about(Vec3{0.3f, 1.0f, -0.2f}, 1.2f);
  // A = R S with S symmetric positive definite: the rotational part is R.
  const Mat3 S{{1.3f, 0.1f, 0.0f, 0.1f, 0.8f, 0.05f, 0.0f, 0.05f, 1.1f}};
  const Mat3 A = R * S;
  const Quat q = extract_rotation(A, quat_identity(), 50);
  EXPECT_LT(max_abs_diff(quat_to_mat(q), R), 1e-4f);
}

TEST(Pbd, ExtractRotationStaysFiniteForFlatAndCollinearShapes) {
  const Mat3 R = rotation_about(Vec3{1, 0, 0}, 0.5f);
  // Collinear: rank one; flat: rank two; zero: no information at all.
  const Mat3 line = R * Mat3{{1, 0, 0, 0, 0, 0, 0, 0, 0}};
  const Mat3 flat = R * Mat3{{1, 0, 0, 0, 1, 0, 0, 0, 0}};
  const Mat3 zero{{0, 0, 0, 0, 0, 0, 0, 0, 0}};
  for (const Mat3* A : {&line, &flat, &zero}) {
    const Quat q = extract_rotation(*A, quat_identity(), 20);
    EXPECT_TRUE(std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z));
    EXPECT_NEAR(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z, 1.0f, 1e-5f);
  }
  // The flat shape still pins the rotation down completely.
  EXPECT_LT(max_abs_diff(quat_to_mat(extract_rotation(flat, quat_identity(), 50)), R), 1e-3f);
}

TEST(Pbd, ExtractRotationConvergesWhereOneAxisDominates) {
  // A box standing on one edge: its edge particles weigh 1e4 times the rest in
  // the match, so A is ~1e4 along the edge and ~1 across it. The rotation
  // about the edge must still come out within a few steps (Mueller 2016's
  // scalar step needs ~1e4 of them, which held such a box on its edge).
  const Mat3 R = rotation_about(Vec3{0, 0, 1}, 0.3f);
  const Mat3 A = R * Mat3{{1, 0, 0, 0, 1, 0, 0, 0, 1e4f}};
  EXPECT_LT(max_abs_diff(quat_to_mat(extract_rotation(A, quat_identity(), 8)), R), 1e-4f);
  // A rotation beyond half a turn from the guess is still found.
  const Mat3 far = rotation_about(Vec3{1, 1, 0}, 2.8f);
  EXPECT_LT(max_abs_diff(quat_to_mat(extract_rotation(far, quat_identity(), 20)), far), 1e-4f);
}

TEST(Pbd, RigidContactPushesDeepOverlapOutAlongTheSurfaceNormal) {
  Vec3 n;
  float depth;
  const float d = 0.02f;
  // i (outer layer of its body) sits 5 mm above j, which is one layer (2 cm)
  // deep inside its body whose way out is +x: i leaves along +x, to one
  // contact distance beyond j's outer layer, whatever the pair direction says.
  ASSERT_TRUE(rigid_contact_frame(Vec3{0, 0.005f, 0}, Vec3{0, 0, 0}, Vec3{0, 1, 0}, 0.0f, Vec3{1, 0, 0}, 0.02f,
                                  rigid_contact_reference(0.0f, 0.02f, 1, 0), d, n, depth));
  EXPECT_NEAR(n.x, 1.0f, 1e-6f);
  EXPECT_NEAR(depth, 0.04f, 1e-6f);
  // j's side of the same pair picks the same reference: equal and opposite.
  Vec3 nj;
  float depth_j;
  ASSERT_TRUE(rigid_contact_frame(Vec3{0, 0, 0}, Vec3{0, 0.005f, 0}, Vec3{1, 0, 0}, 0.02f, Vec3{0, 1, 0}, 0.0f,
                                  rigid_contact_reference(0.02f, 0.0f, 0, 1), d, nj, depth_j));
  EXPECT_NEAR(nj.x, -1.0f, 1e-6f);
  EXPECT_NEAR(depth_j, depth, 1e-7f);
  // Two outer particles: the pair direction, reflected out of the reference's
  // body when it points in (i below j's surface of normal +y goes up).
  ASSERT_TRUE(rigid_contact_frame(Vec3{0.01f, -0.005f, 0}, Vec3{0, 0, 0}, Vec3{0, -1, 0}, 0.0f, Vec3{0, 1, 0}, 0.0f,
                                  false, d, n, depth));
  EXPECT_GT(n.y, 0.0f);
  EXPECT_NEAR(depth, d - std::sqrt(0.01f * 0.01f + 0.005f * 0.005f), 1e-6f);
  // Apart by more than the contact distance: no contact, however deep.
  EXPECT_FALSE(rigid_contact_frame(Vec3{0, 0.03f, 0}, Vec3{0, 0, 0}, Vec3{0, 1, 0}, 0.0f, Vec3{1, 0, 0}, 0.02f,
                                   true, d, n, depth));
}

TEST(Pbd, ABodyTakesItsContactsFrictionAsOneTranslation) {
  // Four contacts that slipped 1 mm along x in all (their shares included),
  // with a static capacity of 2 mm: the body sticks and moves back by the mean.
  Vec3 t = body_friction_translation(Vec3{0.001f, 0, 0}, 0.002f, 0.0016f, 4);
  EXPECT_NEAR(t.x, -0.00025f, 1e-9f);
  EXPECT_NEAR(t.y, 0.0f, 1e-9f);
  // 10 mm of slip beyond it: it slides, the kinetic capacity (1.6 mm) taken
  // off the mean.
  t = body_friction_translation(Vec3{0.01f, 0, 0}, 0.002f, 0.0016f, 4);
  EXPECT_NEAR(t.x, -0.0004f, 1e-9f);
  // No contacts or no slip: nothing.
  EXPECT_EQ(norm(body_friction_translation(Vec3{0.001f, 0, 0}, 0.002f, 0.0016f, 0)), 0.0f);
  EXPECT_EQ(norm(body_friction_translation(Vec3{0, 0, 0}, 0.002f, 0.0016f, 4)), 0.0f);
}

TEST(Pbd, FacingBodiesMeetAtTheirFacesNotInTheDimplesBetweenParticles) {
  const float r = 0.01f;
  const Mat3 I = mat3_identity();
  const uint32_t top = 1u << 2;  // the reference is on its body's top face
  const Vec3 up{0, 1, 0}, down{0, -1, 0};
  Vec3 n;
  float depth;
  // The other body's bottom particle nested in the dimple of a lattice offset
  // sideways by (almost) half a spacing: as spheres it sits sqrt(2) r above
  // the reference and would stay there; against the face it goes up to 2r,
  // so the two faces touch.
  const float nest = std::sqrt(2.0f) * r;
  EXPECT_EQ(rigid_face_contact(Vec3{0.009f, nest, 0.009f}, I, top, up, down, r, n, depth), FaceContact::Touch);
  EXPECT_NEAR(n.y, 1.0f, 1e-6f);
  EXPECT_NEAR(depth, 2.0f * r - nest, 1e-6f);
  // Just beside the reference's cell (x is no open face): a neighbouring cell
  // of the same face owns the place, and this pair does not touch at all.
  EXPECT_EQ(rigid_face_contact(Vec3{0.011f, nest, 0}, I, top, up, down, r, n, depth), FaceContact::Apart);
  // The other particle's way out does not face the face (a side face): not a
  // face contact, whoever decides it.
  EXPECT_EQ(rigid_face_contact(Vec3{0.005f, nest, 0}, I, top, up, Vec3{1, 0, 0}, r, n, depth), FaceContact::NotFacing);
  // Behind the reference's centre: inside its body, not a face contact.
  EXPECT_EQ(rigid_face_contact(Vec3{0, -0.005f, 0}, I, top, up, down, r, n, depth), FaceContact::NotFacing);
}

TEST(Pbd, FluidMeetsARigidCellAtItsFlatFaceAndLeavesByTheNearestOpenFace) {
  const float r = 0.01f, margin = 0.0055f;
  const Mat3 I = mat3_identity();
  const uint32_t top = 1u << 2;  // only +y is on the body's surface
  Vec3 n;
  float depth;
  // Above the face, off the particle's centre by almost r sideways: the face
  // is flat, so the push is straight up to the margin.
  ASSERT_TRUE(body_cell_contact(Vec3{0.009f, 0.012f, -0.009f}, I, top, Vec3{0, 1, 0}, 0.0f, r, margin, n, depth));
  EXPECT_NEAR(n.y, 1.0f, 1e-6f);
  EXPECT_NEAR(depth, r + margin - 0.012f, 1e-6f);
  // Beyond the margin, or beside a closed face: no contact (a neighbour's cell).
  EXPECT_FALSE(body_cell_contact(Vec3{0, 0.016f, 0}, I, top, Vec3{0, 1, 0}, 0.0f, r, margin, n, depth));
  EXPECT_FALSE(body_cell_contact(Vec3{0.0105f, 0.005f, 0}, I, top, Vec3{0, 1, 0}, 0.0f, r, margin, n, depth));
  // Deep in a corner cell (+x and +y open): out by the nearer face, and the
  // corner of the grown cell is square, not rounded.
  const uint32_t corner = 1u | (1u << 2);
  ASSERT_TRUE(body_cell_contact(Vec3{0.008f, 0.002f, 0}, I, corner, Vec3{0.7f, 0.7f, 0}, 0.0f, r, margin, n, depth));
  EXPECT_NEAR(n.x, 1.0f, 1e-6f);
  EXPECT_NEAR(depth, r + margin - 0.008f, 1e-6f);
  EXPECT_TRUE(body_cell_contact(Vec3{0.015f, 0.015f, 0}, I, corner, Vec3{0.7f, 0.7f, 0}, 0.0f, r, margin, n, depth));
  // A rotated body: faces turn with it (body +y is world -x here).
  const Mat3 R = quat_to_mat(quat_axis_angle(Vec3{0, 0, 1}, 0.5f * kPi));
  ASSERT_TRUE(body_cell_contact(Vec3{-0.012f, 0, 0}, R, top, Vec3{-1, 0, 0}, 0.0f, r, margin, n, depth));
  EXPECT_NEAR(n.x, -1.0f, 1e-5f);
  EXPECT_NEAR(depth, r + margin - 0.012f, 1e-5f);
  // An inner cell: out along the particle's way out, beyond the outer layer.
  ASSERT_TRUE(body_cell_contact(Vec3{0.003f, 0, 0}, I, 0u, Vec3{0, 0, 1}, 0.02f, r, margin, n, depth));
  EXPECT_NEAR(n.z, 1.0f, 1e-6f);
  EXPECT_NEAR(depth, 0.02f + r + margin, 1e-6f);
}

TEST(Pbd, RigidCellWeightsTileTheBodyAndTheirGradientsAreExact) {
  const float r = 0.01f;
  // A face of cells (a 9 x 9 patch of the plane y < 0 filled 3 deep): at
  // any point above it the sum is the face weight of its height, wherever it
  // is sideways.
  for (float x : {0.0f, 0.0031f, 0.0077f, 0.01f})
    for (float y : {0.002f, 0.0055f, 0.012f}) {
      double sum = 0;
      for (int i = -4; i <= 4; ++i)
        for (int k = -4; k <= 4; ++k)
          for (int l = 1; l <= 3; ++l) {
            Vec3 g;
            sum += cell_weight(Vec3{x - 2 * r * i, y + r + 2 * r * (l - 1), 0.003f - 2 * r * k}, r, g);
          }
      EXPECT_NEAR(sum, face_weight(y, r), 1e-5) << x << " " << y;
    }
  EXPECT_NEAR(face_weight(0.0f, r), 0.5f, 1e-6f);
  EXPECT_EQ(face_weight(r, r), 0.0f);
  // Nothing beyond 2r along any axis (what the neighbour grid finds).
  Vec3 g;
  EXPECT_EQ(cell_weight(Vec3{0.0201f, 0, 0}, r, g), 0.0f);
  // The gradient against central differences.
  const Vec3 u{0.004f, -0.013f, 0.007f};
  const float e = 1e-5f;
  cell_weight(u, r, g);
  Vec3 dummy;
  const float gx = (cell_weight(u + Vec3{e, 0, 0}, r, dummy) - cell_weight(u - Vec3{e, 0, 0}, r, dummy)) / (2 * e);
  const float gy = (cell_weight(u + Vec3{0, e, 0}, r, dummy) - cell_weight(u - Vec3{0, e, 0}, r, dummy)) / (2 * e);
  EXPECT_NEAR(g.x, gx, 2e-2f * std::fabs(g.y) + 1e-3f);
  EXPECT_NEAR(g.y, gy, 2e-2f * std::fabs(g.y) + 1e-3f);
  EXPECT_GT(g.y, 0.0f);  // below the cell's centre the weight grows upwards
}

TEST(Pbd, SphKernelsAreNormalisedAndPointAway) {
  // poly6 integrates to one over its support (midpoint rule on shells).
  const float h = 0.02f;
  double integral = 0;
  const int shells = 2000;
  for (int i = 0; i < shells; ++i) {
    const double r = (i + 0.5) * h / shells;
    integral += 4.0 * kPi * r * r * poly6(float(r * r), h) * (h / shells);
  }
  EXPECT_NEAR(integral, 1.0, 1e-3);
  // The spiky gradient of x_i - x_j points from j to i with negative sign
  // (the kernel falls with distance).
  const Vec3 g = spiky_gradient(Vec3{0.01f, 0, 0}, 0.01f, h);
  EXPECT_LT(g.x, 0.0f);
  EXPECT_EQ(g.y, 0.0f);
}

TEST(Pbd, SpikyGradientFromTheSquaredDistanceIsTheSameWithoutItsBranches) {
  // grad W = -45 / (pi h^6) (h - r)^2 d / r: at h = 2 cm, d = (6, 8, 0) mm
  // (r = 1 cm), (h - r)^2 / r = 1e-4 / 1e-2 = 1e-2, so the gradient is
  // -45 / (pi * 6.4e-11) * 1e-2 * d = -2.2381e9 * (0.006, 0.008, 0)
  // = (-1.3429e7, -1.7905e7, 0).
  const float h = 0.02f;
  const SphKernels sph(h);
  const Vec3 d{0.006f, 0.008f, 0.0f};
  const Vec3 g = sph.spiky_gradient_sq(d, dot(d, d));
  const double factor = -45.0 / (kPi * 6.4e-11) * 1e-2;
  EXPECT_NEAR(g.x, factor * 0.006, 1e-5 * std::fabs(factor * 0.006));
  EXPECT_NEAR(g.y, factor * 0.008, 1e-5 * std::fabs(factor * 0.008));
  EXPECT_EQ(g.z, 0.0f);
  // Along the radius it agrees with the square root's form to a millionth
  // of the kernel's steepest gradient (45 / (pi h^4), at r -> 0: near h the
  // difference h - r keeps the roundings of r, whichever way r was found);
  // the particle itself (d = 0) and any pair at or beyond h get zero, as the
  // loops that no longer branch on them need.
  const float steepest = float(45.0 / (kPi * std::pow(double(h), 4.0)));
  for (int i = 1; i < 100; ++i) {
    const Vec3 di{h * 0.01f * float(i), 0.0f, 0.0f};
    const Vec3 a = sph.spiky_gradient_sq(di, dot(di, di)), b = sph.spiky_gradient(di, norm(di));
    EXPECT_NEAR(a.x, b.x, 1e-6f * steepest) << i;
  }
  EXPECT_EQ(norm(sph.spiky_gradient_sq(Vec3{0, 0, 0}, 0.0f)), 0.0f);
  EXPECT_EQ(norm(sph.spiky_gradient_sq(Vec3{h, 0, 0}, h * h)), 0.0f);
  EXPECT_EQ(norm(sph.spiky_gradient_sq(Vec3{0, 1.5f * h, 0}, 2.25f * h * h)), 0.0f);
  EXPECT_EQ(sph.poly6(1.5f * h * h), 0.0f);
}

TEST(Pbd, FluidLambdaResistsCompressionOnly) {
  // Compressed by 10%: C = 1.1 - 1 = 0.1, lambda = -C / (grad2 + eps)
  // = -0.1 / (0.5 + 0.01) = -0.1 / 0.51 = -0.196078...
  EXPECT_NEAR(pbf_lambda(1.1f, 0.5f, 1.0f, 0.01f), -0.19607843f, 1e-6f);
  // Numbers exact in binary: C = 0.5, grad2 + eps = 0.25 + 0.25 = 0.5,
  // lambda = -0.5 / 0.5 = -1 exactly.
  EXPECT_EQ(pbf_lambda(1.5f, 0.25f, 1.0f, 0.25f), -1.0f);
  // Unilateral: at and under rest density C = max(ratio - 1, 0) = 0, so
  // lambda = -0 / (grad2 + eps) = 0 however small the denominator.
  EXPECT_EQ(pbf_lambda(1.0f, 0.5f, 1.0f, 0.01f), 0.0f);
  EXPECT_EQ(pbf_lambda(0.7f, 1e-6f, 1.0f, 1e-6f), 0.0f);
  // A particle without mass (pinned or asleep) is not moved, compressed or not.
  EXPECT_EQ(pbf_lambda(1.5f, 0.25f, 0.0f, 0.25f), 0.0f);
}

TEST(Pbd, ArtificialPressureIsMinusKAtTheReferenceDistance) {
  // At r = dq, W(r) / W(dq) = 1 and s_corr = -k * 1^n * inv_lattice_grad2
  // for every n: with W = 2 and 1 / W(dq) = 0.5 the ratio is exactly 1, so
  // s_corr = -0.1 * 0.25 = -0.025 (k = 0.1, inv_lattice_grad2 = 0.25).
  for (int n = 1; n <= 8; ++n) EXPECT_FLOAT_EQ(artificial_pressure(2.0f, 0.5f, 0.1f, n, 0.25f), -0.025f) << n;
  // Half the kernel value of dq: (1/2)^n, exact in binary for each n, so
  // s_corr = -0.1 * 2^-n (n = 4: -0.1 / 16 = -0.00625).
  EXPECT_FLOAT_EQ(artificial_pressure(1.0f, 0.5f, 0.1f, 4, 1.0f), -0.00625f);
  for (int n = 1; n <= 8; ++n)
    EXPECT_FLOAT_EQ(artificial_pressure(1.0f, 0.5f, 0.1f, n, 1.0f), -0.1f * std::ldexp(1.0f, -n)) << n;
  // A ratio of 0.9: 0.9^3 = 0.729, 0.9^8 = 0.43046721.
  EXPECT_NEAR(artificial_pressure(0.9f, 1.0f, 1.0f, 3, 1.0f), -0.729f, 1e-6f);
  EXPECT_NEAR(artificial_pressure(0.9f, 1.0f, 1.0f, 8, 1.0f), -0.43046721f, 1e-6f);
  // Beyond the kernel's radius W = 0: no pressure.
  EXPECT_EQ(artificial_pressure(0.0f, 0.5f, 0.1f, 4, 1.0f), 0.0f);
  // With the real poly6 (h = 2 cm, dq = 0.2 h): W(dq) * (1 / W(dq)) is 1 to
  // within a rounding, so s_corr is -k * inv_lattice_grad2 = -0.1 * 0.5.
  const SphKernels sph(0.02f);
  const float dq = 0.2f * 0.02f;
  const float w_dq = sph.poly6(dq * dq);
  EXPECT_NEAR(artificial_pressure(w_dq, 1.0f / w_dq, 0.1f, 4, 0.5f), -0.05f, 1e-7f);
}

TEST(Pbd, ShapeMatchRecoversATranslationAndAQuarterTurn) {
  // A regular tetrahedron of rest offsets q (centred: sum q = 0, and
  // sum q q^T = 4 s^2 I for the corners (+-s, +-s, +-s) with an even number
  // of minus signs), moved to p = t + Rz q, Rz the quarter turn about z
  // ((x, y, z) -> (-y, x, z)), matched with equal weights from a last centre
  // ref 1 cm off t and the identity as guess. By hand: the offsets' mean is
  // off = t - ref + Rz mean(q) = t - ref, rest_off = 0, and
  // A = sum (Rz q)(q)^T = Rz (4 s^2 I), whose rotation is Rz; the centre is
  // ref + off - Rz rest_off = t.
  const float s = 0.1f;
  const Vec3 rest[4] = {{s, s, s}, {s, -s, -s}, {-s, s, -s}, {-s, -s, s}};
  const Vec3 t{0.5f, 1.0f, -0.25f};
  Vec3 p[4];
  for (int i = 0; i < 4; ++i) p[i] = t + Vec3{-rest[i].y, rest[i].x, rest[i].z};
  const ShapeMatch m = match_shape(
      0, 4, t + Vec3{0.01f, 0, 0}, quat_identity(), [&](int i) { return p[i]; }, [&](int i) { return rest[i]; },
      [](int) { return 1.0f; });
  EXPECT_LT(max_abs_diff(quat_to_mat(m.rotation), rotation_about({0, 0, 1}, 0.5f * kPi)), 1e-5f);
  // The quaternion of a quarter turn about z: (cos 45, 0, 0, sin 45), up to sign.
  const float sign = m.rotation.w < 0.0f ? -1.0f : 1.0f;
  EXPECT_NEAR(sign * m.rotation.w, 0.70710678f, 1e-5f);
  EXPECT_NEAR(sign * m.rotation.z, 0.70710678f, 1e-5f);
  EXPECT_NEAR(m.center.x, t.x, 1e-6f);
  EXPECT_NEAR(m.center.y, t.y, 1e-6f);
  EXPECT_NEAR(m.center.z, t.z, 1e-6f);
}

// The cube of ShapeMatchFollowsTheParticlesThatTouch: side 2s, its four
// bottom corners touching (weight kContactWeight) at rest, the four top ones
// (weight 1) stretched up by d.
void touching_cube(float s, float d, Vec3 rest[8], Vec3 p[8], float weight[8]) {
  int i = 0;
  for (int y = -1; y <= 1; y += 2)
    for (int x = -1; x <= 1; x += 2)
      for (int z = -1; z <= 1; z += 2, ++i) {
        rest[i] = Vec3{s * float(x), s * float(y), s * float(z)};
        p[i] = rest[i] + Vec3{0, y > 0 ? d : 0.0f, 0};
        weight[i] = y < 0 ? kContactWeight : 1.0f;
      }
}

TEST(Pbd, ShapeMatchFollowsTheParticlesThatTouch) {
  // A cube of side 2s whose four bottom corners (y = -s) touch the scene
  // and weigh kContactWeight = 1e4 in the match, the four top ones 1. The
  // bottom sits at its rest place, the top is stretched up by d. By hand
  // (ref = 0): msum = 4e4 + 4 = 40004, off - rest_off = 4 d / 40004 along y
  // = d / 10001, and A is symmetric (a stretch along y), so the rotation
  // stays the identity and the centre moves up by d / 10001 = 1e-6 m for
  // d = 1 cm: the body follows its contacts. With equal weights it would
  // move up by d / 2. In float the two weighted means (sums of ~2000 m
  // divided by 40004) each round by ~6e-8 of s = 5 cm, 3e-9 m, so the centre
  // is d / 10001 to 1e-8 m: a hundredth of the move, and far from d / 2.
  const float s = 0.05f, d = 0.01f;
  Vec3 rest[8], p[8];
  float weight[8];
  touching_cube(s, d, rest, p, weight);
  const ShapeMatch m = match_shape(
      0, 8, Vec3{0, 0, 0}, quat_identity(), [&](int k) { return p[k]; }, [&](int k) { return rest[k]; },
      [&](int k) { return weight[k]; });
  EXPECT_LT(max_abs_diff(quat_to_mat(m.rotation), quat_to_mat(quat_identity())), 1e-6f);
  EXPECT_NEAR(m.center.y, d / 10001.0f, 1e-8f);
  EXPECT_NEAR(m.center.x, 0.0f, 1e-8f);
  EXPECT_NEAR(m.center.z, 0.0f, 1e-8f);
  const ShapeMatch even = match_shape(
      0, 8, Vec3{0, 0, 0}, quat_identity(), [&](int k) { return p[k]; }, [&](int k) { return rest[k]; },
      [](int) { return 1.0f; });
  EXPECT_NEAR(even.center.y, 0.5f * d, 1e-8f);
}

// Lanes as a GPU block shares a body's loops (BlockLanes, core/lanes.h):
// lane l takes particles first + l, then every `count` lanes, and the lanes'
// results combine pairwise (count a power of two).
struct StridedLanes {
  int count;
  bool leader() const { return true; }
  template <class F>
  void for_each(int first, int n, F f) const {
    for (int lane = 0; lane < count; ++lane)
      for (int i = first + lane; i < first + n; i += count) f(i);
  }
  template <class T, class Term, class Op>
  T reduce(int first, int n, T identity, Term term, Op op) const {
    std::vector<T> shares(std::size_t(count), identity);
    for (int lane = 0; lane < count; ++lane)
      for (int i = first + lane; i < first + n; i += count) shares[std::size_t(lane)] = op(shares[std::size_t(lane)], term(i));
    for (int stride = count / 2; stride > 0; stride /= 2)
      for (int lane = 0; lane < stride; ++lane)
        shares[std::size_t(lane)] = op(shares[std::size_t(lane)], shares[std::size_t(lane + stride)]);
    return shares[0];
  }
  template <class T, class Term>
  T sum(int first, int n, Term term) const {
    return reduce(first, n, T{}, term, SumOp{});
  }
};

TEST(Pbd, ShapeMatchSharedByLanesGivesTheHandDerivedMatch) {
  // The two cases above, their sums shared out over 2, 4 and 8 lanes (more
  // lanes than particles too, as a GPU block of 128 threads has for a small
  // body): the same rotation and centre as derived by hand there.
  const float s = 0.05f, d = 0.01f;
  Vec3 rest[8], p[8];
  float weight[8];
  touching_cube(s, d, rest, p, weight);
  const float t = 0.1f;
  const Vec3 tetra_rest[4] = {{t, t, t}, {t, -t, -t}, {-t, t, -t}, {-t, -t, t}};
  const Vec3 shift{0.5f, 1.0f, -0.25f};
  Vec3 tetra[4];
  for (int k = 0; k < 4; ++k) tetra[k] = shift + Vec3{-tetra_rest[k].y, tetra_rest[k].x, tetra_rest[k].z};
  for (const int lanes : {2, 4, 8, 16}) {
    const StridedLanes group{lanes};
    const ShapeMatch m = match_shape(
        group, 0, 8, Vec3{0, 0, 0}, quat_identity(), [&](int k) { return p[k]; }, [&](int k) { return rest[k]; },
        [&](int k) { return weight[k]; });
    EXPECT_LT(max_abs_diff(quat_to_mat(m.rotation), quat_to_mat(quat_identity())), 1e-6f) << lanes << " lanes";
    EXPECT_NEAR(m.center.y, d / 10001.0f, 1e-8f) << lanes << " lanes";
    EXPECT_NEAR(m.center.x, 0.0f, 1e-8f) << lanes << " lanes";
    const ShapeMatch turn = match_shape(
        group, 0, 4, shift + Vec3{0.01f, 0, 0}, quat_identity(), [&](int k) { return tetra[k]; },
        [&](int k) { return tetra_rest[k]; }, [](int) { return 1.0f; });
    EXPECT_LT(max_abs_diff(quat_to_mat(turn.rotation), rotation_about({0, 0, 1}, 0.5f * kPi)), 1e-5f) << lanes;
    EXPECT_NEAR(turn.center.x, shift.x, 1e-6f) << lanes << " lanes";
    EXPECT_NEAR(turn.center.y, shift.y, 1e-6f) << lanes << " lanes";
    EXPECT_NEAR(turn.center.z, shift.z, 1e-6f) << lanes << " lanes";
  }
}

TEST(Shapes, BoxAndSphereFillTheirVolume) {
  const auto box = box_points(Vec3{0.04f, 0.04f, 0.04f}, 0.02f);
  EXPECT_EQ(box.size(), 64u);  // 4 x 4 x 4 particles of 2 cm in an 8 cm box
  const auto one = box_points(Vec3{0.005f, 0.005f, 0.005f}, 0.02f);
  EXPECT_EQ(one.size(), 1u);
  const auto ball = sphere_points(0.05f, 0.01f);
  // Volume of the sphere the centres fill, within a lattice cell per unit area.
  const double expected = 4.0 / 3.0 * kPi * std::pow(0.045, 3) / 1e-6;
  EXPECT_NEAR(double(ball.size()), expected, 0.15 * expected);
}

TEST(Shapes, ClosedMeshIsFilledAndAnOpenOneIsRefused) {
  // A unit-ish cube as 12 triangles.
  const std::vector<Vec3> v = {{0, 0, 0}, {0.1f, 0, 0}, {0.1f, 0.1f, 0}, {0, 0.1f, 0},
                               {0, 0, 0.1f}, {0.1f, 0, 0.1f}, {0.1f, 0.1f, 0.1f}, {0, 0.1f, 0.1f}};
  std::vector<std::array<int, 3>> t = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                                       {3, 6, 2}, {3, 7, 6}, {0, 4, 7}, {0, 7, 3}, {1, 2, 6}, {1, 6, 5}};
  const auto pts = mesh_points(v, t, 0.02f);
  EXPECT_EQ(pts.size(), 125u);  // 5 per axis: particles of 2 cm across a 10 cm cube
  EXPECT_THROW(mesh_points(v, {{0, 2, 1}, {0, 1, 9}}, 0.02f), std::invalid_argument);
}

TEST(Shapes, RigidSurfaceGivesDepthAndTheWayOut) {
  const auto box = box_points(Vec3{0.04f, 0.04f, 0.04f}, 0.02f);  // 4 x 4 x 4
  const auto surf = rigid_surface(box, 0.02f);
  ASSERT_EQ(surf.size(), box.size());
  int inner = 0;
  for (std::size_t i = 0; i < box.size(); ++i) {
    const Vec3 q = box[i];
    const bool on_outer = std::fabs(q.x) > 0.02f || std::fabs(q.y) > 0.02f || std::fabs(q.z) > 0.02f;
    if (on_outer) {
      EXPECT_EQ(surf[i].depth, 0.0f);
      // Out of the box: the normal points away from the centre.
      EXPECT_GT(dot(surf[i].normal, q), 0.0f);
      EXPECT_NEAR(norm(surf[i].normal), 1.0f, 1e-5f);
    } else {
      ++inner;
      EXPECT_NEAR(surf[i].depth, 0.02f, 1e-6f);  // one layer below the outer one
      EXPECT_NEAR(norm(surf[i].normal), 1.0f, 1e-5f);
    }
  }
  EXPECT_EQ(inner, 8);
  // Open faces: those without a face neighbour (a corner has three).
  for (std::size_t i = 0; i < box.size(); ++i) {
    const Vec3 q = box[i];
    uint32_t expect = 0;
    const float c[3] = {q.x, q.y, q.z};
    for (int a = 0; a < 3; ++a) {
      if (c[a] > 0.02f) expect |= 1u << (2 * a);
      if (c[a] < -0.02f) expect |= 1u << (2 * a + 1);
    }
    EXPECT_EQ(surf[i].open_faces, expect) << q.x << " " << q.y << " " << q.z;
  }
  // The middle of a face points straight out of it.
  for (std::size_t i = 0; i < box.size(); ++i)
    if (box[i].y > 0.02f && std::fabs(box[i].x) < 0.02f && std::fabs(box[i].z) < 0.02f)
      EXPECT_GT(surf[i].normal.y, 0.99f);
  // A flat sheet is all surface, and inside it out is either way: no normal.
  const auto sheet = box_points(Vec3{0.05f, 0.005f, 0.05f}, 0.02f);
  for (const SurfacePoint& p : rigid_surface(sheet, 0.02f)) EXPECT_EQ(p.depth, 0.0f);
  const auto flat = rigid_surface(sheet, 0.02f);
  EXPECT_EQ(norm(flat[sheet.size() / 2].normal), 0.0f);
}
