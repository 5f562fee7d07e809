// urdfdom parsing behind liesvf's pre-checks (urdf_parse.hpp), shared by the robot and the scene loaders.
#include "urdf_parse.hpp"

#include <algorithm>
#include <console_bridge/console.h>
#include <mutex>
#include <string>
#include <tinyxml.h>
#include <urdf_parser/urdf_parser.h>
#include <vector>

#include "liesvf/errors.hpp"

namespace liesvf {
namespace detail {
namespace {

// urdfdom reports why a parse failed through console_bridge (stderr by default). Capture those messages for the
// exception instead; warnings (e.g. undefined materials) do not matter to kinematics and are dropped. The handler
// is process-global, hence the lock.
class ErrorCapture : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char*, int) override {
    if (level < console_bridge::CONSOLE_BRIDGE_LOG_ERROR) return;
    if (!messages.empty()) messages += "; ";
    messages += text;
  }
  std::string messages;
};

urdf::ModelInterfaceSharedPtr parse_urdf(const std::string& xml, std::string& errors) {
  static std::mutex mutex;
  const std::lock_guard<std::mutex> lock(mutex);
  ErrorCapture capture;
  console_bridge::useOutputHandler(&capture);
  urdf::ModelInterfaceSharedPtr model;
  try {
    model = urdf::parseURDF(xml);
  } catch (const std::exception& e) {
    capture.messages += std::string(capture.messages.empty() ? "" : "; ") + e.what();
  } catch (...) {
    capture.messages += "unknown exception";
  }
  console_bridge::restorePreviousOutputHandler();
  errors = capture.messages;
  return model;
}

// Deeper than any URDF needs (real ones nest ~4 levels); TinyXML recurses once per level and urdfdom's parse time
// grows quadratically with the depth (3x10^4 levels: ~40 s), so the depth is bounded before urdfdom sees the text.
constexpr int kMaxXmlDepth = 128;

// Element nesting depth of `xml` by one linear scan (comments, CDATA, processing instructions, declarations and
// quoted attribute values skipped). Malformed text is left for the parser to reject; this only bounds the depth.
int xml_depth(const std::string& xml) {
  int depth = 0, deepest = 0;
  const std::size_t n = xml.size();
  auto skip_past = [&](std::size_t from, const char* end) {
    const std::size_t at = xml.find(end, from);
    return at == std::string::npos ? n : at + std::char_traits<char>::length(end);
  };
  for (std::size_t i = xml.find('<'); i < n; i = xml.find('<', i)) {
    if (xml.compare(i, 4, "<!--") == 0) { i = skip_past(i + 4, "-->"); continue; }
    if (xml.compare(i, 9, "<![CDATA[") == 0) { i = skip_past(i + 9, "]]>"); continue; }
    if (xml.compare(i, 2, "<?") == 0) { i = skip_past(i + 2, "?>"); continue; }
    const bool closing = i + 1 < n && xml[i + 1] == '/';
    const bool declaration = i + 1 < n && xml[i + 1] == '!';
    char quote = 0;
    std::size_t j = i + 1;
    for (; j < n; ++j) {  // to the tag's '>', outside quotes
      const char c = xml[j];
      if (quote) { if (c == quote) quote = 0; }
      else if (c == '"' || c == '\'') quote = c;
      else if (c == '>') break;
    }
    const bool self_closing = j < n && xml[j - 1] == '/';
    if (closing) --depth;
    else if (!declaration && !self_closing) deepest = std::max(deepest, ++depth);
    i = j;
  }
  return deepest;
}

// Checks made before urdfdom parses the text, for inputs it handles badly: a nesting depth that makes it slow, and a
// robot whose every link is a joint's child: urdfdom refuses that ("No root link found") but leaks the link graph it
// has built (the links hold shared pointers round the cycle).
void precheck_urdf(const std::string& xml, const std::string& where) {
  if (xml_depth(xml) > kMaxXmlDepth) {
    throw FormatError(where + "XML nested deeper than " + std::to_string(kMaxXmlDepth) + " elements");
  }
  TiXmlDocument doc;
  doc.Parse(xml.c_str());
  if (doc.Error()) return;  // urdfdom reports it, with its own message
  const TiXmlElement* robot = doc.FirstChildElement("robot");
  if (!robot) return;
  std::vector<std::string> links, children;
  for (const TiXmlElement* e = robot->FirstChildElement("link"); e; e = e->NextSiblingElement("link")) {
    if (const char* name = e->Attribute("name")) links.emplace_back(name);
  }
  for (const TiXmlElement* e = robot->FirstChildElement("joint"); e; e = e->NextSiblingElement("joint")) {
    const TiXmlElement* child = e->FirstChildElement("child");
    if (const char* name = child ? child->Attribute("link") : nullptr) children.emplace_back(name);
  }
  std::sort(children.begin(), children.end());
  const bool has_root = std::any_of(links.begin(), links.end(), [&](const std::string& l) {
    return !std::binary_search(children.begin(), children.end(), l);
  });
  if (!links.empty() && !has_root) {
    throw FormatError(where + "not valid URDF: no root link: every link is the child of a joint (the kinematic graph is a cycle)");
  }
}

}  // namespace

urdf::ModelInterfaceSharedPtr parse_urdf_checked(const std::string& xml, const std::string& where) {
  precheck_urdf(xml, where);
  std::string errors;
  urdf::ModelInterfaceSharedPtr model = parse_urdf(xml, errors);
  if (!model) throw FormatError(where + "not valid URDF: " + (errors.empty() ? "parse failed" : errors));
  return model;
}

}  // namespace detail
}  // namespace liesvf
