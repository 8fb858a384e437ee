// An output directory that is replaced as a whole: every file is written into a hidden staging folder
// beside it (`.<name>.tmp-<pid>`), and commit() swaps the staging folder into place with one rename
// (RENAME_EXCHANGE when the folder exists), then deletes what it replaced. A failed or interrupted run
// (SIGINT, SIGTERM: install_interrupt_cleanup) leaves the previous contents of the folder intact and no
// staging folder behind; a new run never mixes with files of an earlier one.
#pragma once
#include <string>
#include <vector>

namespace tessera {

class OutputDir {
 public:
  // Creates the staging folder (and the missing parents of dir); throws InputError if it cannot, or if
  // dir exists, is not empty and holds no stats.json or config.json (not a Tessera output: never replaced).
  explicit OutputDir(std::string dir);
  // Removes the staging folder when not committed, and the parent folders this object created when they
  // are left empty (a run that failed before writing anything leaves nothing behind).
  OutputDir(const OutputDir&) = delete;
  OutputDir& operator=(const OutputDir&) = delete;

  // Path to write `relative` to, inside the staging folder (sub-folders created).
  std::string file(const std::string& relative);
  void write_text(const std::string& relative, const std::string& text);
  ~OutputDir();
  void commit();
  // The staging folder while uncommitted (writers that make their own files put them here), the final
  // folder after commit().
  const std::string& path() const { return committed_ ? dir_ : staging_; }
  const std::string& final_path() const { return dir_; }

 private:
  std::string dir_, staging_;
  bool committed_ = false;
  std::vector<std::string> created_;  // parent folders that did not exist before, innermost first
};

// Blocks SIGINT and SIGTERM in this thread (so in every thread created after it) and starts a thread
// that, on either signal, removes the staging folders of the OutputDirs alive and then ends the process
// with that signal. Call first in main().
void install_interrupt_cleanup();

}  // namespace tessera
