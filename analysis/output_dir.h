// An output directory that is written atomically per file: every file goes to a temporary name and is
// renamed into place by commit(); without commit (a failed run) the temporaries are removed.
#pragma once
#include <string>
#include <vector>

namespace tessera {

class OutputDir {
 public:
  explicit OutputDir(std::string dir);  // creates dir; throws InputError if it cannot
  // Removes uncommitted temporaries, and without a commit the folders this object created when they are
  // left empty (a run that failed before writing anything leaves nothing behind).
  OutputDir(const OutputDir&) = delete;
  OutputDir& operator=(const OutputDir&) = delete;

  // Temporary path to write `relative` to (sub-folders created); registered for commit.
  std::string file(const std::string& relative);
  void write_text(const std::string& relative, const std::string& text);
  ~OutputDir();
  void commit();
  const std::string& path() const { return dir_; }

 private:
  std::string dir_;
  std::vector<std::pair<std::string, std::string>> pending_;  // temp, final
  bool committed_ = false;
  std::vector<std::string> created_;  // folders that did not exist before, innermost first
};

}  // namespace tessera
