// Scene::from_yaml_file / from_yaml_string: the YAML scene format (scene.hpp) read with yaml-cpp, every entry's keys
// and values checked and every error naming the entry ("obstacles[2] (capsule): radius must be > 0, ...").
#include <yaml-cpp/yaml.h>

#include <charconv>
#include <cmath>
#include <limits>
#include <string>
#include <system_error>
#include <vector>

#include "../io/text_file.hpp"
#include "checks.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/scene/scene.hpp"

namespace liesvf {
namespace {

// The keys each type takes, `type` first; a key not listed is refused (a typo must not silently drop a value).
struct TypeKeys {
  const char* type;
  std::vector<std::string> keys;
  std::vector<std::string> optional;
};
const std::vector<TypeKeys>& type_keys() {
  static const std::vector<TypeKeys> kTypes = {
      {"sphere", {"type", "center", "radius"}, {}},
      {"box", {"type", "center", "half_extents"}, {"rpy"}},
      {"capsule", {"type", "a", "b", "radius"}, {}},
      {"cylinder", {"type", "a", "b", "radius"}, {}},
      {"plane", {"type", "point", "normal"}, {}},
  };
  return kTypes;
}

std::string join(const std::vector<std::string>& words) {
  std::string out;
  for (const std::string& w : words) out += (out.empty() ? "" : ", ") + w;
  return out;
}

// " (line 4)" for a node that knows where it came from (yaml-cpp counts from 0).
std::string at(const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  return mark.is_null() || mark.line < 0 ? "" : " (line " + std::to_string(mark.line + 1) + ")";
}

// The document being read: the prefix of every message ("scene YAML 'f.yaml': ") and the readers of values.
class Reader {
 public:
  explicit Reader(const std::string& source) : where_("scene YAML " + source + ": ") {}
  const std::string& where() const { return where_; }

  // "scene YAML 'f.yaml': obstacles[2] (capsule): " ("" names the document itself)
  std::string prefix(const std::string& entry) const { return where_ + (entry.empty() ? "" : entry + ": "); }
  [[noreturn]] void format(const std::string& entry, const std::string& message, const YAML::Node& node) const {
    throw FormatError(prefix(entry) + message + at(node));
  }

  // A mapping whose keys are strings, none repeated and each in `allowed`, with every key of `required`.
  void check_keys(const YAML::Node& map, const std::string& entry, const std::vector<std::string>& required,
                  const std::vector<std::string>& optional) const {
    if (!map.IsMap()) {
      const char* want = entry.empty() ? "the document must be a mapping with the key 'obstacles'"
                                     : "must be a mapping";
      format(entry, want, map);
    }
    std::vector<std::string> seen;
    for (const auto& kv : map) {
      if (!kv.first.IsScalar()) format(entry, "a key that is not a string", kv.first);
      const std::string& key = kv.first.Scalar();
      for (const std::string& s : seen) {
        if (s == key) format(entry, "repeated key '" + key + "'", kv.first);
      }
      seen.push_back(key);
      bool known = false;
      for (const auto* list : {&required, &optional}) {
        for (const std::string& k : *list) known = known || k == key;
      }
      if (!known) {
        std::vector<std::string> all = required;
        all.insert(all.end(), optional.begin(), optional.end());
        format(entry, "unknown key '" + key + "' (expected " + join(all) + ")", kv.first);
      }
    }
    for (const std::string& k : required) {
      if (!map[k]) format(entry, "missing key '" + k + "'", map);
    }
  }

  // A number: YAML's .nan / .inf spellings and what std::from_chars reads (locale-independent, unlike strtod).
  double number(const YAML::Node& node, const std::string& entry, const std::string& key) const {
    if (!node.IsScalar()) format(entry, key + " must be a number", node);
    const std::string& text = node.Scalar();
    constexpr double kNaN = std::numeric_limits<double>::quiet_NaN(), kInf = std::numeric_limits<double>::infinity();
    double v = 0.0;
    if (text == ".nan" || text == ".NaN" || text == ".NAN") {
      v = kNaN;
    } else if (text == ".inf" || text == ".Inf" || text == ".INF" || text == "+.inf" || text == "+.Inf" ||
               text == "+.INF") {
      v = kInf;
    } else if (text == "-.inf" || text == "-.Inf" || text == "-.INF") {
      v = -kInf;
    } else {
      const char* begin = text.data();
      const char* end = begin + text.size();
      if (begin != end && *begin == '+') ++begin;  // from_chars takes no '+'
      const auto [stop, ec] = std::from_chars(begin, end, v, std::chars_format::general);
      if (ec == std::errc::result_out_of_range) {
        throw DomainError(prefix(entry) + key + " is out of the range of a double (" + text + ")" + at(node));
      }
      if (ec != std::errc() || stop != end || begin == end) {
        format(entry, key + " must be a number, got '" + text + "'", node);
      }
    }
    if (!std::isfinite(v)) throw DomainError(prefix(entry) + key + " is not finite (" + text + ")" + at(node));
    return v;
  }

  Eigen::Vector3d vector3(const YAML::Node& node, const std::string& entry, const std::string& key) const {
    if (!node.IsSequence() || node.size() != 3) {
      const std::string got = node.IsSequence() ? std::to_string(node.size()) + " entries" : "not a list";
      format(entry, key + " must be a list of 3 numbers, got " + got, node);
    }
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) v[i] = number(node[i], entry, key + "[" + std::to_string(i) + "]");
    return v;
  }

 private:
  std::string where_;
};

Obstacle read_obstacle(const Reader& r, const YAML::Node& node, std::size_t index) {
  const std::string base = "obstacles[" + std::to_string(index) + "]";
  if (!node.IsMap()) r.format(base, "must be a mapping with a 'type' key", node);
  const YAML::Node type_node = node["type"];
  if (!type_node) r.format(base, "missing key 'type'", node);
  if (!type_node.IsScalar()) r.format(base, "type must be a string", type_node);
  const std::string type = type_node.Scalar();
  const TypeKeys* spec = nullptr;
  for (const TypeKeys& t : type_keys()) {
    if (type == t.type) spec = &t;
  }
  if (!spec) {
    r.format(base, "unknown type '" + type + "' (expected sphere, box, capsule, cylinder or plane)", type_node);
  }
  const std::string entry = base + " (" + type + ")";
  r.check_keys(node, entry, spec->keys, spec->optional);

  Obstacle o;
  if (type == "sphere") {
    o = Sphere{r.vector3(node["center"], entry, "center"), r.number(node["radius"], entry, "radius")};
  } else if (type == "box") {
    Box b;
    b.center = r.vector3(node["center"], entry, "center");
    b.half_extents = r.vector3(node["half_extents"], entry, "half_extents");
    if (node["rpy"]) b.rotation = detail::rpy_rotation(r.vector3(node["rpy"], entry, "rpy"));
    o = b;
  } else if (type == "capsule") {
    o = Capsule{r.vector3(node["a"], entry, "a"), r.vector3(node["b"], entry, "b"),
                r.number(node["radius"], entry, "radius")};
  } else if (type == "cylinder") {
    o = Cylinder{r.vector3(node["a"], entry, "a"), r.vector3(node["b"], entry, "b"),
                 r.number(node["radius"], entry, "radius")};
  } else {
    o = Plane{r.vector3(node["point"], entry, "point"), r.vector3(node["normal"], entry, "normal")};
  }
  std::string what;
  const detail::Problem p = detail::find_problem(o, what);
  if (p != detail::Problem::kNone) detail::throw_problem(p, r.prefix(entry) + what + at(node));
  return o;
}

Scene read_scene(const std::string& text, const std::string& source) {
  const Reader r(source);
  try {
    std::vector<YAML::Node> docs;
    try {
      docs = YAML::LoadAll(text);
    } catch (const YAML::Exception& e) {
      throw FormatError(r.where() + "malformed YAML: " + e.what());
    }
    if (docs.empty() || docs[0].IsNull()) {
      throw FormatError(r.where() + "empty document (expected a mapping with the key 'obstacles')");
    }
    if (docs.size() > 1) throw FormatError(r.where() + std::to_string(docs.size()) + " YAML documents (expected one)");
    const YAML::Node& root = docs[0];
    r.check_keys(root, "", {"obstacles"}, {"margin"});
    const YAML::Node list = root["obstacles"];
    if (!list.IsSequence()) r.format("obstacles", "must be a list (use [] for none)", list);
    std::vector<Obstacle> obstacles;
    obstacles.reserve(list.size());
    for (std::size_t i = 0; i < list.size(); ++i) obstacles.push_back(read_obstacle(r, list[i], i));
    double margin = 0.0;
    if (root["margin"]) margin = detail::checked_margin(r.number(root["margin"], "", "margin"), r.where());
    return Scene(std::move(obstacles), margin);
  } catch (const YAML::Exception& e) {
    // a node access the checks above did not foresee: still a bad document, never another exception type
    throw FormatError(r.where() + "malformed YAML: " + e.what());
  }
}

}  // namespace

Scene Scene::from_yaml_file(const std::string& path) {
  return read_scene(detail::read_text_file(path, "scene YAML"), "'" + path + "'");
}

Scene Scene::from_yaml_string(const std::string& text) { return read_scene(text, "(string)"); }

}  // namespace liesvf
