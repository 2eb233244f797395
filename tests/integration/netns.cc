#include "tests/integration/netns.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include <nlohmann/json.hpp>

namespace e2eaff::testing {

namespace {
constexpr const char* kStalePrefix = "e2eaff-it-";
const char* const kSuffix[] = {"srv", "a", "b"};

void KillAndDelete(const std::string& ip, const std::string& ns) {
  // Whatever still runs inside (processes of this test or of a crashed one).
  CommandResult pids = RunCommand(ip + " netns pids " + ns, false);
  std::istringstream in(pids.output);
  long pid = 0;
  while (in >> pid) {
    if (pid > 1) kill(static_cast<pid_t>(pid), SIGKILL);
  }
  RunCommand(ip + " netns del " + ns);
}
}  // namespace

CommandResult RunCommand(const std::string& command, bool merge_stderr) {
  CommandResult r;
  const std::string full = command + (merge_stderr ? " 2>&1" : " 2>/dev/null");
  std::FILE* p = popen(full.c_str(), "r");
  if (p == nullptr) {
    r.output = "popen failed";
    return r;
  }
  char buf[4096];
  size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof(buf), p)) > 0) r.output.append(buf, n);
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string IpBinary() {
  for (const char* p : {"/usr/sbin/ip", "/sbin/ip", "/usr/bin/ip", "/bin/ip"}) {
    if (access(p, X_OK) == 0) return p;
  }
  return "";
}

NetnsTopology::NetnsTopology(std::string base) : base_(std::move(base)), ip_(IpBinary()) {
  if (base_.empty()) base_ = kStalePrefix + std::to_string(getpid());
}

NetnsTopology::~NetnsTopology() { Destroy(); }

std::string NetnsTopology::ns(Host h) const { return base_ + "-" + kSuffix[h]; }

std::string NetnsTopology::HostIp(Host h) {
  switch (h) {
    case kHostA: return "10.231.1.2";
    case kHostB: return "10.231.2.2";
    default: return ServerIp();
  }
}

std::string NetnsTopology::ServerSideDevice(Host h) { return h == kHostB ? "to-b" : "to-a"; }

std::vector<std::string> NetnsTopology::ExecPrefix(Host h) const {
  return {ip_, "netns", "exec", ns(h)};
}

std::string NetnsTopology::ShellPrefix(Host h) const { return ip_ + " netns exec " + ns(h) + " "; }

bool NetnsTopology::Step(const std::string& args, std::string* why) {
  const std::string cmd = ip_ + " " + args;
  CommandResult r = RunCommand(cmd);
  if (r.exit_code == 0) return true;
  if (why != nullptr) {
    *why = "`" + cmd + "` failed (exit " + std::to_string(r.exit_code) + "): " + r.output;
  }
  return false;
}

bool NetnsTopology::Create(std::string* why) {
  if (ip_.empty()) {
    if (why != nullptr) *why = "iproute2's `ip` is not installed (looked in /usr/sbin, /sbin, /usr/bin, /bin)";
    return false;
  }
  Destroy();
  const std::string srv = ns(kServer), a = ns(kHostA), b = ns(kHostB);
  // Marked created first: a failure half-way is undone by Destroy().
  created_ = true;
  const std::vector<std::string> steps = {
      "netns add " + srv,
      "netns add " + a,
      "netns add " + b,
      "-n " + srv + " link set lo up",
      "-n " + a + " link set lo up",
      "-n " + b + " link set lo up",
      // Both ends are created directly inside the namespaces.
      "link add to-a netns " + srv + " type veth peer name uplink netns " + a,
      "link add to-b netns " + srv + " type veth peer name uplink netns " + b,
      "-n " + srv + " addr add " + ServerIp() + "/32 dev lo",
      "-n " + srv + " addr add 10.231.1.1/24 dev to-a",
      "-n " + srv + " addr add 10.231.2.1/24 dev to-b",
      "-n " + a + " addr add " + HostIp(kHostA) + "/24 dev uplink",
      "-n " + b + " addr add " + HostIp(kHostB) + "/24 dev uplink",
      "-n " + srv + " link set to-a up",
      "-n " + srv + " link set to-b up",
      "-n " + a + " link set uplink up",
      "-n " + b + " link set uplink up",
      "-n " + a + " route add default via 10.231.1.1 dev uplink",
      "-n " + b + " route add default via 10.231.2.1 dev uplink",
  };
  for (const auto& s : steps) {
    if (!Step(s, why)) {
      Destroy();
      return false;
    }
  }
  // `ip netns exec` needs to work too (it remounts /sys in a private mount
  // namespace, which some containers refuse).
  CommandResult r = RunCommand(ShellPrefix(kHostA) + "/bin/true");
  if (r.exit_code != 0) {
    if (why != nullptr) *why = "`" + ShellPrefix(kHostA) + "/bin/true` failed: " + r.output;
    Destroy();
    return false;
  }
  return true;
}

void NetnsTopology::Destroy() {
  if (!created_ || ip_.empty()) return;
  for (Host h : {kHostA, kHostB, kServer}) KillAndDelete(ip_, ns(h));
  created_ = false;
}

void NetnsTopology::RemoveStale() {
  const std::string ip = IpBinary();
  if (ip.empty()) return;
  CommandResult list = RunCommand(ip + " netns list", false);
  std::istringstream in(list.output);
  std::string line;
  const std::string prefix = kStalePrefix;
  while (std::getline(in, line)) {
    const std::string name = line.substr(0, line.find(' '));
    if (name.compare(0, prefix.size(), prefix) != 0) continue;
    const long pid = std::strtol(name.c_str() + prefix.size(), nullptr, 10);
    if (pid <= 0 || pid == getpid()) continue;
    if (kill(static_cast<pid_t>(pid), 0) == -1 && errno == ESRCH) KillAndDelete(ip, name);
  }
}

bool NetnsTopology::SetLinkUp(Host h, bool up, std::string* why) {
  return Step("-n " + ns(kServer) + " link set " + ServerSideDevice(h) + (up ? " up" : " down"), why);
}

int64_t NetnsTopology::Counter(Host h, const char* direction) const {
  CommandResult r =
      RunCommand(ip_ + " -n " + ns(kServer) + " -s -j link show dev " + ServerSideDevice(h), false);
  if (r.exit_code != 0) return -1;
  auto j = nlohmann::json::parse(r.output, nullptr, false);
  if (j.is_discarded() || !j.is_array() || j.empty()) return -1;
  const auto& s = j[0];
  if (!s.contains("stats64") || !s["stats64"].contains(direction)) return -1;
  return s["stats64"][direction].value("bytes", int64_t{-1});
}

int64_t NetnsTopology::RxBytes(Host h) const { return Counter(h, "rx"); }
int64_t NetnsTopology::TxBytes(Host h) const { return Counter(h, "tx"); }

}  // namespace e2eaff::testing
