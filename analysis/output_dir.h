// An output directory that is written atomically per file: every file goes to a temporary name and is
// renamed into place by commit(); without commit (a failed run) the temporaries are removed.
#pragma once
#include <string>
#include <vector>

namespace tessera {

class OutputDir {
 public:
  explicit OutputDir(std::string dir);  // creates dir; throws InputError if it cannot
  ~OutputDir();                         // removes uncommitted temporaries
  OutputDir(const OutputDir&) = delete;
  OutputDir& operator=(const OutputDir&) = delete;

  // Temporary path to write `relative` to (sub-folders created); registered for commit.
  std::string file(const std::string& relative);
  void write_text(const std::string& relative, const std::string& text);
  void commit();
  const std::string& path() const { return dir_; }

 private:
  std::string dir_;
  std::vector<std::pair<std::string, std::string>> pending_;  // temp, final
  bool committed_ = false;
};

}  // namespace tessera
