// Errors for the two places where bad input arrives: prep and package loading
// (STYLE.md section 7). The runtime step never throws.
#pragma once

#include <stdexcept>
#include <string>

namespace vessel {

// An input problem: names the file, the element or section, and what is wrong.
// what() is one line meant for the user, e.g.
//   "aorta.vpkg: section 'spokes': array 'vertex' names vertex 9001 but the surface has 6468"
class InputError : public std::runtime_error {
 public:
  InputError(std::string file, std::string where, std::string problem)
      : std::runtime_error(compose(file, where, problem)),
        file_(std::move(file)), where_(std::move(where)), problem_(std::move(problem)) {}

  const std::string& file() const { return file_; }
  const std::string& where() const { return where_; }
  const std::string& problem() const { return problem_; }

 private:
  static std::string compose(const std::string& file, const std::string& where,
                             const std::string& problem) {
    std::string s = file.empty() ? std::string("<input>") : file;
    if (!where.empty()) s += ": " + where;
    return s + ": " + problem;
  }
  std::string file_, where_, problem_;
};

}  // namespace vessel
