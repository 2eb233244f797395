// Three "hosts" on one machine for multi-host integration tests: Linux
// network namespaces joined by veth links, made with iproute2 (`ip`).
//
//   <base>-a  uplink 10.231.1.2/24 ──veth── to-a 10.231.1.1/24 ┐
//                                                              ├ <base>-srv, service
//   <base>-b  uplink 10.231.2.2/24 ──veth── to-b 10.231.2.1/24 ┘ address 10.231.0.1/32 on lo
//
// The hosts route everything via their one uplink; the server namespace owns
// the service address, so both hosts reach it and nothing else. No interface
// is created in the caller's namespace, and the addresses exist only inside
// the three namespaces (no clash with the machine's own networks or with a
// parallel run, whose namespaces have other names).
//
// Contract: Create() either builds the whole topology or removes what it made
// and reports the failing command with its output (the caller skips: no root,
// no CAP_SYS_ADMIN, no `ip`). The destructor kills what still runs inside the
// namespaces and deletes them (the veths go with them). Names carry the
// creating process's id; RemoveStale() deletes those of processes that no
// longer exist (a crashed earlier run). Not thread-safe; call from the test's
// thread. Commands are run through /bin/sh with fixed, generated arguments.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace e2eaff::testing {

struct CommandResult {
  int exit_code = -1;  // the shell's exit status, -1 when it could not run
  std::string output;  // stdout (and stderr when asked for)
};
// Runs `command` with /bin/sh -c; with `merge_stderr` stderr is captured too.
CommandResult RunCommand(const std::string& command, bool merge_stderr = true);

// Absolute path of iproute2's `ip`, or empty when it is not installed.
std::string IpBinary();

class NetnsTopology {
 public:
  enum Host { kServer = 0, kHostA = 1, kHostB = 2 };

  // `base` prefixes the namespace names; "e2eaff-it-<pid>" by default.
  explicit NetnsTopology(std::string base = "");
  ~NetnsTopology();
  NetnsTopology(const NetnsTopology&) = delete;
  NetnsTopology& operator=(const NetnsTopology&) = delete;

  // Builds the topology; on failure `*why` names the command and its output.
  bool Create(std::string* why);
  void Destroy();

  // Deletes namespaces named "e2eaff-it-<pid>-..." whose <pid> is gone.
  static void RemoveStale();

  std::string ns(Host h) const;
  static std::string ServerIp() { return "10.231.0.1"; }
  static std::string HostIp(Host h);
  // The server-side end of a host's link ("to-a", "to-b").
  static std::string ServerSideDevice(Host h);

  // argv prefix that runs a program inside host h: {ip, netns, exec, NS}.
  std::vector<std::string> ExecPrefix(Host h) const;
  // Shell command prefix "ip netns exec NS " for RunCommand.
  std::string ShellPrefix(Host h) const;

  // `ip link set` on the server-side end of host h's link.
  bool SetLinkUp(Host h, bool up, std::string* why = nullptr);
  // Byte counters of the server-side end of host h's link (-1 on error).
  int64_t RxBytes(Host h) const;
  int64_t TxBytes(Host h) const;

 private:
  bool Step(const std::string& args, std::string* why);
  int64_t Counter(Host h, const char* direction) const;

  std::string base_;
  std::string ip_;
  bool created_ = false;
};

}  // namespace e2eaff::testing
