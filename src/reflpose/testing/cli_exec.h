// Test support: runs the reflpose binary (path given by the REFLPOSE_CLI compile
// definition of the test target) and captures its exit code and output.
#pragma once

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace reflpose::testing {

struct ExecResult {
  int code;         // exit status (-1 if the process did not exit normally)
  std::string out;  // stdout and stderr
};

inline ExecResult ExecCli(const std::string& cli, const std::string& args) {
  const std::string cmd = cli + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  while (p && fgets(buf.data(), buf.size(), p)) out += buf.data();
  const int st = p ? pclose(p) : -1;
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, out};
}

}  // namespace reflpose::testing
