// Atomic per-file output: files are written under temporary names beside their final names and renamed
// by commit(), so a failed run never leaves half-written files that look complete.
#include "output_dir.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <system_error>

#include "sim/common.h"

namespace fs = std::filesystem;

namespace tessera {

OutputDir::OutputDir(std::string dir) : dir_(std::move(dir)) {
  std::error_code ec;
  for (fs::path p = fs::absolute(fs::path(dir_), ec); !p.empty() && !fs::exists(p, ec); p = p.parent_path()) {
    created_.push_back(p.string());
    if (p == p.parent_path()) break;
  }
  fs::create_directories(dir_, ec);
  if (ec || !fs::is_directory(dir_))
    throw InputError("cannot create output directory '" + dir_ + "'" + (ec ? ": " + ec.message() : ""));
}

OutputDir::~OutputDir() {
  // Whatever is still pending was never committed: remove it, never throw from here.
  for (const auto& [temp, final_path] : pending_) {
    std::error_code ec;
    fs::remove(temp, ec);
  }
  if (committed_) return;
  // fs::remove deletes a folder only when empty: folders holding anything are kept.
  for (const std::string& d : created_) {
    std::error_code ec;
    if (fs::is_directory(d, ec) && fs::is_empty(d, ec)) fs::remove(d, ec);
  }
}

std::string OutputDir::file(const std::string& relative) {
  const fs::path rel(relative);
  if (relative.empty() || rel.is_absolute())
    throw InputError("output file '" + relative + "' must be a relative path inside '" + dir_ + "'");
  for (const auto& part : rel)
    if (part == "..") throw InputError("output file '" + relative + "' must stay inside '" + dir_ + "'");
  const std::string final_path = (fs::path(dir_) / rel).string();
  // Asking twice for one file gives the same temporary (one registration).
  for (const auto& [temp, dest] : pending_)
    if (dest == final_path) return temp;
  std::error_code ec;
  // Sub-folders made here are deeper than the output folder: they go first in the clean-up order.
  std::vector<std::string> made;
  for (fs::path p = fs::path(final_path).parent_path(); !p.empty() && !fs::exists(p, ec); p = p.parent_path())
    made.push_back(p.string());
  created_.insert(created_.begin(), made.begin(), made.end());
  fs::create_directories(fs::path(final_path).parent_path(), ec);
  if (ec)
    throw InputError("cannot create folder '" + fs::path(final_path).parent_path().string() + "': " + ec.message());
  // The pid keeps concurrent runs writing to the same folder from sharing a temporary.
  std::string temp = final_path + ".tmp-" + std::to_string(::getpid());
  pending_.emplace_back(temp, final_path);
  return temp;
}

void OutputDir::write_text(const std::string& relative, const std::string& text) {
  const std::string temp = file(relative);
  std::ofstream out(temp, std::ios::binary | std::ios::trunc);
  out << text;
  out.close();
  if (!out) throw InputError("cannot write '" + temp + "'");
}

void OutputDir::commit() {
  // Rename one by one; a file is dropped from pending_ once in place, so a failure part way leaves the
  // rest to the destructor's clean-up.
  while (!pending_.empty()) {
    const auto [temp, final_path] = pending_.front();
    std::error_code ec;
    // A registered name that was never written (the writer skipped it) is not an error.
    if (fs::exists(temp, ec)) {
      fs::rename(temp, final_path, ec);
      if (ec) throw InputError("cannot move '" + temp + "' to '" + final_path + "': " + ec.message());
    }
    pending_.erase(pending_.begin());
  }
  committed_ = true;
}

}  // namespace tessera
