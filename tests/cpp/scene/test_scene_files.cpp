// Building scenes: the constructor's checks, YAML scene files (the example format, every bad case a typed error naming
// the entry, nothing partial) and a URDF's collision geometry (the SE(2) peg wall where se2_peg/scene.py puts it,
// joint origins composed, meshes and bad sizes refused).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <unistd.h>
#include <vector>

#include "liesvf/errors.hpp"
#include "liesvf/scene/scene.hpp"

using liesvf::Box;
using liesvf::Capsule;
using liesvf::Cylinder;
using liesvf::Obstacle;
using liesvf::Plane;
using liesvf::Scene;
using liesvf::Sphere;
using Eigen::Vector3d;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

bool contains(const std::string& text, const std::string& part) { return text.find(part) != std::string::npos; }

std::filesystem::path temp_file(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / ("liesvf_scene_" + std::to_string(getpid()) + "_" + name);
  std::ofstream(path) << text;
  return path;
}

const char* kExample = R"(obstacles:
  - {type: sphere, center: [0.5, 0.0, 1.1], radius: 0.08}
  - {type: box, center: [0.6, -0.2, 0.9], half_extents: [0.1, 0.1, 0.05], rpy: [0, 0, 0.3]}
  - {type: capsule, a: [0.4, 0.3, 0.8], b: [0.4, 0.3, 1.2], radius: 0.03}
  - {type: cylinder, a: [0.0, 0.5, 0.8], b: [0.0, 0.5, 1.0], radius: 0.05}
  - {type: plane, point: [0, 0, 0.75], normal: [0, 0, 1]}
margin: 0.02
)";

// The example with one substring replaced (the bad cases edit a valid file).
std::string example_with(const std::string& from, const std::string& to) {
  std::string text = kExample;
  const std::size_t at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  return text.replace(at, from.size(), to);
}

}  // namespace

// Every check of the constructor: the type, and the message naming the obstacle and the value.
TEST(SceneChecks, BadObstaclesAndMarginsAreTypedErrorsNamingTheObstacle) {
  const double nan = std::nan("");
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d scaled = 1.01 * I;
  struct Case {
    Obstacle o;
    bool domain;
    const char* words;
  };
  const Case cases[] = {
      {Sphere{Vector3d(0, 0, 0), 0.0}, false, "obstacle 1 (sphere): radius must be > 0, got 0"},
      {Sphere{Vector3d(0, 0, 0), -0.1}, false, "radius must be > 0, got -0.1"},
      {Sphere{Vector3d(0, nan, 0), 0.1}, true, "(sphere): center is not finite"},
      {Sphere{Vector3d(0, 0, 0), kInf}, true, "radius is not finite"},
      {Sphere{Vector3d(2e6, 0, 0), 0.1}, true, "center has a coordinate beyond 1e6 m"},
      {Box{Vector3d::Zero(), Vector3d(0.1, 0, 0.1), I}, false, "(box): half_extents must be > 0, got [0.1, 0, 0.1]"},
      {Box{Vector3d::Zero(), Vector3d(0.1, 0.1, 0.1), scaled}, true, "(box): rotation is not a rotation"},
      {Box{Vector3d::Zero(), Vector3d(0.1, 0.1, 0.1), -I}, true, "rotation is not a rotation"},
      {Capsule{Vector3d(1, 1, 1), Vector3d(1, 1, 1), 0.1}, false, "(capsule): a and b must be distinct points"},
      {Capsule{Vector3d(0, 0, 0), Vector3d(1, 1, 1), -1.0}, false, "(capsule): radius must be > 0"},
      {Cylinder{Vector3d(0, 0, 0), Vector3d(0, 0, 1e-12), 0.1}, false, "(cylinder): a and b must be distinct"},
      {Cylinder{Vector3d(0, 0, 0), Vector3d(0, 0, kInf), 0.1}, true, "(cylinder): b is not finite"},
      {Plane{Vector3d::Zero(), Vector3d::Zero()}, false, "(plane): normal must be non-zero"},
      {Plane{Vector3d::Zero(), Vector3d(nan, 0, 1)}, true, "(plane): normal is not finite"},
  };
  for (const Case& c : cases) {
    try {
      const Scene s({Sphere{Vector3d(0, 0, 0), 1.0}, c.o});
      ADD_FAILURE() << "accepted: " << c.words;
    } catch (const liesvf::DomainError& e) {
      EXPECT_TRUE(c.domain) << e.what();
      EXPECT_NE(std::string(e.what()).find(c.words), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("scene: obstacle 1"), std::string::npos) << e.what();
    } catch (const liesvf::ModelError& e) {
      EXPECT_FALSE(c.domain) << e.what();
      EXPECT_NE(std::string(e.what()).find(c.words), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(Scene({}, -0.01), liesvf::ModelError);
  EXPECT_THROW(Scene({}, nan), liesvf::DomainError);
  EXPECT_THROW(Scene({}, kInf), liesvf::DomainError);
  // within 1e-6 of a rotation: accepted and stored as the nearest rotation
  Eigen::Matrix3d near = I;
  near(0, 1) = 5e-7;
  const Scene s({Box{Vector3d::Zero(), Vector3d(0.1, 0.2, 0.3), near}}, 0.0);
  const Eigen::Matrix3d& R = std::get<Box>(s.obstacle(0)).rotation;
  EXPECT_LT((R.transpose() * R - I).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LT((R - near).cwiseAbs().maxCoeff(), 1e-6);
}

TEST(SceneYaml, TheExampleLoadsWithEveryParameter) {
  const Scene s = Scene::from_yaml_string(kExample);
  ASSERT_EQ(s.size(), 5u);
  EXPECT_EQ(s.margin(), 0.02);
  const auto& sphere = std::get<Sphere>(s.obstacle(0));
  EXPECT_EQ(sphere.center, Vector3d(0.5, 0.0, 1.1));
  EXPECT_EQ(sphere.radius, 0.08);
  const auto& box = std::get<Box>(s.obstacle(1));
  EXPECT_EQ(box.center, Vector3d(0.6, -0.2, 0.9));
  EXPECT_EQ(box.half_extents, Vector3d(0.1, 0.1, 0.05));
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(0.3, Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_LT((box.rotation - Rz).cwiseAbs().maxCoeff(), 1e-15);
  const auto& capsule = std::get<Capsule>(s.obstacle(2));
  EXPECT_EQ(capsule.a, Vector3d(0.4, 0.3, 0.8));
  EXPECT_EQ(capsule.b, Vector3d(0.4, 0.3, 1.2));
  EXPECT_EQ(capsule.radius, 0.03);
  const auto& cylinder = std::get<Cylinder>(s.obstacle(3));
  EXPECT_EQ(cylinder.a, Vector3d(0.0, 0.5, 0.8));
  EXPECT_EQ(cylinder.radius, 0.05);
  const auto& plane = std::get<Plane>(s.obstacle(4));
  EXPECT_EQ(plane.point, Vector3d(0, 0, 0.75));
  EXPECT_EQ(plane.normal, Vector3d(0, 0, 1));
  // below the table: inside the half-space; above the sphere: its distance
  EXPECT_NEAR(s.distance(Vector3d(2, 2, 0.7)), -0.05, 1e-15);
  Vector3d g;
  EXPECT_NEAR(s.distance(Vector3d(0.5, 0.0, 1.3), g), 0.12, 1e-15);
  EXPECT_LT((g - Vector3d::UnitZ()).norm(), 1e-15);
  // the box's rpy: a corner of the rotated box is on its surface
  EXPECT_NEAR(s.obstacle_distance(1, box.center + Rz * Vector3d(0.1, -0.1, 0.05), g), 0.0, 1e-15);

  // the same from a file; rpy optional; no obstacles at all
  const auto path = temp_file("example.yaml", kExample);
  EXPECT_EQ(Scene::from_yaml_file(path.string()).size(), 5u);
  std::filesystem::remove(path);
  const Scene axis_box = Scene::from_yaml_string(
      "obstacles:\n  - type: box\n    center: [0, 0, 0]\n    half_extents: [1, 2, 3]\n");
  EXPECT_EQ(std::get<Box>(axis_box.obstacle(0)).rotation, Eigen::Matrix3d::Identity());
  EXPECT_EQ(axis_box.margin(), 0.0);
  const Scene none = Scene::from_yaml_string("obstacles: []\nmargin: 0.1\n");
  EXPECT_TRUE(none.empty());
  EXPECT_EQ(none.distance(Vector3d::Zero()), kInf);
  EXPECT_EQ(Scene::from_yaml_string("obstacles: [{type: sphere, center: [+1, -2.5e-1, 3], radius: 1.}]\n").size(), 1u);
}

// Every bad case: the error type, the entry named and the problem stated; the scene loaded before is untouched.
TEST(SceneYaml, BadFilesAreTypedErrorsNamingTheEntry) {
  enum Kind { kFormat, kDomain, kModel };
  struct Case {
    std::string text;
    Kind kind;
    std::string words;
  };
  const std::vector<Case> cases = {
      {example_with("type: capsule", "type: cone"), kFormat, "obstacles[2]: unknown type 'cone'"},
      {example_with(", radius: 0.08", ""), kFormat, "obstacles[0] (sphere): missing key 'radius'"},
      {example_with("radius: 0.08", "radius: 0.08, colour: red"), kFormat, "obstacles[0] (sphere): unknown key 'colour'"},
      {example_with("radius: 0.08", "radius: 0.08, radius: 0.1"), kFormat, "(sphere): repeated key 'radius'"},
      {example_with("{type: sphere, ", "{"), kFormat, "obstacles[0]: missing key 'type'"},
      {example_with("center: [0.5, 0.0, 1.1]", "center: [0.5, 0.0]"), kFormat,
       "obstacles[0] (sphere): center must be a list of 3 numbers, got 2 entries"},
      {example_with("rpy: [0, 0, 0.3]", "rpy: [0, 0, 0.3, 1]"), kFormat, "(box): rpy must be a list of 3 numbers, got 4"},
      {example_with("center: [0.5, 0.0, 1.1]", "center: 0.5"), kFormat, "center must be a list of 3 numbers, got not a list"},
      {example_with("radius: 0.08", "radius: big"), kFormat, "(sphere): radius must be a number, got 'big'"},
      {example_with("radius: 0.08", "radius: [0.08]"), kFormat, "(sphere): radius must be a number"},
      {example_with("radius: 0.08", "radius: 0x10"), kFormat, "radius must be a number, got '0x10'"},
      {example_with("radius: 0.03", "radius: -0.03"), kModel, "obstacles[2] (capsule): radius must be > 0, got -0.03"},
      {example_with("radius: 0.08", "radius: 0"), kModel, "obstacles[0] (sphere): radius must be > 0, got 0"},
      {example_with("radius: 0.05", "radius: -1"), kModel, "obstacles[3] (cylinder): radius must be > 0"},
      {example_with("half_extents: [0.1, 0.1, 0.05]", "half_extents: [0.1, 0, 0.05]"), kModel,
       "obstacles[1] (box): half_extents must be > 0, got [0.1, 0, 0.05]"},
      {example_with("half_extents: [0.1, 0.1, 0.05]", "half_extents: [0.1, -0.1, 0.05]"), kModel, "half_extents must be > 0"},
      {example_with("normal: [0, 0, 1]", "normal: [0, 0, 0]"), kModel, "obstacles[4] (plane): normal must be non-zero"},
      {example_with("b: [0.4, 0.3, 1.2]", "b: [0.4, 0.3, 0.8]"), kModel, "obstacles[2] (capsule): a and b must be distinct"},
      {example_with("b: [0.0, 0.5, 1.0]", "b: [0.0, 0.5, 0.8]"), kModel, "obstacles[3] (cylinder): a and b must be distinct"},
      {example_with("margin: 0.02", "margin: -0.02"), kModel, "margin must be >= 0, got -0.02"},
      {example_with("radius: 0.08", "radius: .nan"), kDomain, "obstacles[0] (sphere): radius is not finite (.nan)"},
      {example_with("radius: 0.08", "radius: nan"), kDomain, "radius is not finite (nan)"},
      {example_with("center: [0.5, 0.0, 1.1]", "center: [0.5, .inf, 1.1]"), kDomain, "center[1] is not finite (.inf)"},
      {example_with("rpy: [0, 0, 0.3]", "rpy: [0, -.inf, 0.3]"), kDomain, "(box): rpy[1] is not finite"},
      {example_with("normal: [0, 0, 1]", "normal: [0, 0, .NaN]"), kDomain, "(plane): normal[2] is not finite"},
      {example_with("a: [0.4, 0.3, 0.8]", "a: [0.4, 0.3, 1e999]"), kDomain, "(capsule): a[2] is out of the range"},
      {example_with("point: [0, 0, 0.75]", "point: [0, 0, 2e6]"), kDomain, "(plane): point has a coordinate beyond 1e6 m"},
      {example_with("margin: 0.02", "margin: .inf"), kDomain, "margin is not finite"},
      {example_with("margin: 0.02", "margins: 0.02"), kFormat, "unknown key 'margins' (expected obstacles, margin)"},
      {"margin: 0.1\n", kFormat, "missing key 'obstacles'"},
      {"obstacles: {type: sphere}\n", kFormat, "obstacles: must be a list"},
      {"obstacles: [1]\n", kFormat, "obstacles[0]: must be a mapping"},
      {"- 1\n- 2\n", kFormat, "the document must be a mapping"},
      {"", kFormat, "empty document"},
      {"obstacles: []\n---\nobstacles: []\n", kFormat, "2 YAML documents"},
      {"obstacles: [{type: sphere, center: [0, 0, 0]", kFormat, "malformed YAML"},
      {"obstacles: [}\n", kFormat, "malformed YAML"},
      {std::string(5000, '[') + std::string(5000, ']'), kFormat, "malformed YAML"},  // yaml-cpp's depth guard
  };
  const Scene before = Scene::from_yaml_string(kExample);
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    Scene s = before;
    try {
      s = Scene::from_yaml_string(c.text);
      ADD_FAILURE() << "accepted";
    } catch (const liesvf::FormatError& e) {
      EXPECT_EQ(c.kind, kFormat) << e.what();
      EXPECT_TRUE(contains(e.what(), c.words)) << e.what();
      EXPECT_TRUE(contains(e.what(), "scene YAML (string): ")) << e.what();
    } catch (const liesvf::DomainError& e) {
      EXPECT_EQ(c.kind, kDomain) << e.what();
      EXPECT_TRUE(contains(e.what(), c.words)) << e.what();
    } catch (const liesvf::ModelError& e) {
      EXPECT_EQ(c.kind, kModel) << e.what();
      EXPECT_TRUE(contains(e.what(), c.words)) << e.what();
    }
    EXPECT_EQ(s.size(), 5u);  // nothing partial: the assignment never happened
  }
  // a file's errors name the file and the line of the entry
  const auto path = temp_file("bad.yaml", example_with("radius: 0.03", "radius: -0.03"));
  try {
    (void)Scene::from_yaml_file(path.string());
    ADD_FAILURE();
  } catch (const liesvf::ModelError& e) {
    EXPECT_TRUE(contains(e.what(), "scene YAML '" + path.string() + "': obstacles[2] (capsule): radius must be > 0"));
    EXPECT_TRUE(contains(e.what(), "(line 4)")) << e.what();
  }
  std::filesystem::remove(path);
}

TEST(SceneYaml, UnreadablePathsAreIoErrors) {
  const auto dir = std::filesystem::temp_directory_path();
  for (const std::string& path : {std::string("/nonexistent/scene.yaml"), dir.string(), std::string("/dev/null"),
                                  std::string(""), std::string("a\0b", 3)}) {
    EXPECT_THROW(Scene::from_yaml_file(path), liesvf::IoError) << path;
    EXPECT_THROW(Scene::from_urdf_file(path), liesvf::IoError) << path;
  }
}

namespace {
// Where se2_peg/scene.py says the wall is: [x_lo, y_lo, x_hi, y_hi] (BOXES there).
const double kWallBoxes[3][4] = {{1.6, -2.0, 2.0, 2.0}, {1.315, -2.0, 1.585, -0.1}, {1.315, 0.1, 1.585, 2.0}};
}  // namespace

TEST(SceneUrdf, ThePegWallIsWhereTheExperimentPutsIt) {
  const Scene s = Scene::from_urdf_file(LIESVF_SOURCE_DIR "/urdf/planar_wall_with_hole.urdf", 0.01);
  ASSERT_EQ(s.size(), 3u);
  EXPECT_EQ(s.margin(), 0.01);
  std::vector<bool> matched(3, false);
  for (const Obstacle& o : s.obstacles()) {
    const Box& b = std::get<Box>(o);
    EXPECT_EQ(b.rotation, Eigen::Matrix3d::Identity());
    const Vector3d lo = b.center - b.half_extents, hi = b.center + b.half_extents;
    EXPECT_NEAR(lo.z(), -0.05, 1e-12);  // the wall is 0.1 m thick, centred on the plane of the arm
    EXPECT_NEAR(hi.z(), 0.05, 1e-12);
    for (int k = 0; k < 3; ++k) {
      const double* w = kWallBoxes[k];
      if (std::abs(lo.x() - w[0]) < 1e-12 && std::abs(lo.y() - w[1]) < 1e-12 && std::abs(hi.x() - w[2]) < 1e-12 &&
          std::abs(hi.y() - w[3]) < 1e-12) {
        matched[static_cast<std::size_t>(k)] = true;
      }
    }
  }
  EXPECT_EQ(matched, std::vector<bool>(3, true));
  // the hole: 0.2 m wide between the pieces; the goal tip (1.54, 0) is 0.06 m from the back wall
  EXPECT_NEAR(s.distance(Vector3d(1.45, 0.0, 0.0)), 0.1, 1e-12);
  EXPECT_NEAR(s.distance(Vector3d(1.54, 0.0, 0.0)), 0.06, 1e-12);
  EXPECT_NEAR(s.distance(Vector3d(1.0, 0.0, 0.0)), std::hypot(0.315, 0.1), 1e-12);  // in front: the pieces' corners
}

namespace {
// A root, a fixed joint (xyz + rpy), a link with a cylinder and a box at offsets, a revolute joint (at zero) and a
// link with a sphere: placements worked out by hand below.
std::string chain_urdf(const std::string& link2_geometry = R"(<sphere radius="0.05"/>)") {
  return R"(<?xml version="1.0"?>
<robot name="chain">
  <link name="root"/>
  <joint name="j1" type="fixed">
    <origin xyz="1 0 0" rpy="0 0 1.5707963267948966"/><parent link="root"/><child link="l1"/>
  </joint>
  <link name="l1">
    <collision><origin xyz="0 0.5 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.1" length="0.4"/></geometry></collision>
    <collision><origin xyz="0 0 0.2"/><geometry><box size="0.2 0.4 0.6"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute">
    <origin xyz="0 0 1"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" velocity="1" effort="1"/>
    <parent link="l1"/><child link="l2"/>
  </joint>
  <link name="l2">
    <collision><origin xyz="0.1 0 0"/><geometry>)" + link2_geometry + R"(</geometry></collision>
  </link>
</robot>
)";
}
}  // namespace

TEST(SceneUrdf, JointOriginsAreComposedFromTheRootWithMovableJointsAtZero) {
  const Scene s = Scene::from_urdf_string(chain_urdf());
  ASSERT_EQ(s.size(), 3u);
  // l1 = Rz(pi/2) at (1, 0, 0). The cylinder's origin is (1, 0, 0) + Rz (0, 0.5, 0) = (0.5, 0, 0); its z axis
  // Rz Rx(pi/2) e_z = Rz (0, -1, 0) = (1, 0, 0): the segment (0.3, 0, 0) - (0.7, 0, 0).
  const auto& cyl = std::get<Cylinder>(s.obstacle(0));
  EXPECT_LT((cyl.a - Vector3d(0.3, 0, 0)).norm(), 1e-12);
  EXPECT_LT((cyl.b - Vector3d(0.7, 0, 0)).norm(), 1e-12);
  EXPECT_EQ(cyl.radius, 0.1);
  // the box: centre (1, 0, 0.2), axes rotated by Rz(pi/2), half extents half the size
  const auto& box = std::get<Box>(s.obstacle(1));
  EXPECT_LT((box.center - Vector3d(1, 0, 0.2)).norm(), 1e-12);
  EXPECT_EQ(box.half_extents, Vector3d(0.1, 0.2, 0.3));
  EXPECT_LT((box.rotation - Eigen::AngleAxisd(M_PI / 2, Vector3d::UnitZ()).toRotationMatrix()).norm(), 1e-12);
  // l2 at (1, 0, 0) + Rz (0, 0, 1) = (1, 0, 1), the joint at zero; the sphere at (1, 0, 1) + Rz (0.1, 0, 0)
  const auto& sphere = std::get<Sphere>(s.obstacle(2));
  EXPECT_LT((sphere.center - Vector3d(1, 0.1, 1)).norm(), 1e-12);
  EXPECT_EQ(sphere.radius, 0.05);
  // the box's world extent: x in [0.8, 1.2] (its y), y in [-0.1, 0.1] (its x)
  Vector3d g;
  EXPECT_NEAR(s.obstacle_distance(1, Vector3d(1.5, 0, 0.2), g), 0.3, 1e-12);
}

TEST(SceneUrdf, MeshesBadSizesCyclesAndBadTextAreTypedErrors) {
  struct Case {
    std::string xml;
    std::string words;
  };
  const std::vector<Case> model_errors = {
      {chain_urdf(R"(<mesh filename="package://x/arm.stl"/>)"), "link 'l2', collision 0: a mesh ('package://x/arm.stl')"},
      {chain_urdf(R"(<sphere radius="-0.05"/>)"), "link 'l2', collision 0 (sphere): radius must be > 0, got -0.05"},
      {chain_urdf(R"(<sphere radius="0"/>)"), "link 'l2', collision 0 (sphere): radius must be > 0"},
      {chain_urdf(R"(<box size="0.1 0 0.1"/>)"), "link 'l2', collision 0 (box): size must be > 0, got [0.1, 0, 0.1]"},
      {chain_urdf(R"(<cylinder radius="0.1" length="0"/>)"), "link 'l2', collision 0 (cylinder): length must be > 0"},
      {chain_urdf(R"(<cylinder radius="-0.1" length="0.2"/>)"), "link 'l2', collision 0 (cylinder): radius must be > 0"},
  };
  for (const Case& c : model_errors) {
    try {
      (void)Scene::from_urdf_string(c.xml);
      ADD_FAILURE() << "accepted: " << c.words;
    } catch (const liesvf::ModelError& e) {
      EXPECT_TRUE(contains(e.what(), "URDF (string): " + c.words)) << e.what();
    }
  }
  // a real robot whose collisions are meshes: refused, naming the first such link
  try {
    (void)Scene::from_urdf_file(LIESVF_SOURCE_DIR "/urdf/kuka_lwr4.urdf");
    ADD_FAILURE();
  } catch (const liesvf::ModelError& e) {
    EXPECT_TRUE(contains(e.what(), "a mesh")) << e.what();
    EXPECT_TRUE(contains(e.what(), "link '")) << e.what();
  }
  // cycles urdfdom accepts: a link with two parent joints, a joint that is its own parent
  EXPECT_THROW(Scene::from_urdf_file(LIESVF_TEST_DATA_DIR "/urdf/bad_cycle.urdf"), liesvf::ModelError);
  EXPECT_THROW(Scene::from_urdf_file(LIESVF_TEST_DATA_DIR "/urdf/bad_self_loop.urdf"), liesvf::Error);
  // not URDF, a cycle with no root (the robot loader's pre-check), too deep
  EXPECT_THROW(Scene::from_urdf_string("<robot"), liesvf::FormatError);
  EXPECT_THROW(Scene::from_urdf_string("obstacles: []"), liesvf::FormatError);
  EXPECT_THROW(Scene::from_urdf_file(LIESVF_TEST_DATA_DIR "/urdf/bad_cycle_no_root.urdf"), liesvf::FormatError);
  std::string deep = "<robot name='r'><link name='a'/>";
  for (int i = 0; i < 3000; ++i) deep += "<x>";
  for (int i = 0; i < 3000; ++i) deep += "</x>";
  EXPECT_THROW(Scene::from_urdf_string(deep + "</robot>"), liesvf::FormatError);
  // the margin
  EXPECT_THROW(Scene::from_urdf_string(chain_urdf(), -0.1), liesvf::ModelError);
  EXPECT_THROW(Scene::from_urdf_string(chain_urdf(), std::nan("")), liesvf::DomainError);
  // no collision at all: an empty scene
  EXPECT_TRUE(Scene::from_urdf_string("<robot name='r'><link name='a'/></robot>").empty());
}
