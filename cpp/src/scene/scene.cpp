// Building and editing a Scene (scene.hpp): the checked constructor, obstacle access and replace. The queries are
// in distance.cpp, the loaders in yaml_loader.cpp and urdf_loader.cpp.
#include "liesvf/scene/scene.hpp"

#include <string>
#include <utility>

#include "checks.hpp"
#include "liesvf/errors.hpp"

namespace liesvf {

Scene::Scene(std::vector<Obstacle> obstacles, double margin)
    : obstacles_(std::move(obstacles)), margin_(detail::checked_margin(margin, "scene: ")) {
  for (std::size_t i = 0; i < obstacles_.size(); ++i) {
    obstacles_[i] = detail::checked_obstacle(obstacles_[i], [i] { return "scene: obstacle " + std::to_string(i); });
  }
}

const Obstacle& Scene::obstacle(std::size_t i) const {
  if (i >= obstacles_.size()) {
    throw ShapeError("scene: no obstacle " + std::to_string(i) + " (the scene has " +
                     std::to_string(obstacles_.size()) + ")");
  }
  return obstacles_[i];
}

void Scene::replace(std::size_t i, const Obstacle& obstacle) {
  const Obstacle& old = this->obstacle(i);
  if (old.index() != obstacle.index()) {
    throw ModelError("scene: obstacle " + std::to_string(i) + " is a " + obstacle_type_name(old) +
                     ", cannot replace it by a " + obstacle_type_name(obstacle));
  }
  // checked into a local first: a throw leaves the scene unchanged
  const Obstacle checked =
      detail::checked_obstacle(obstacle, [i] { return "scene: obstacle " + std::to_string(i); });
  obstacles_[i] = checked;
}

}  // namespace liesvf
