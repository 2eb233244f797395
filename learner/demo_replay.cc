#include "learner/demo_replay.h"

#include <algorithm>

#include "absl/strings/str_cat.h"

namespace e2eaff::learner {

DemoReplay::DemoReplay(int64_t capacity, int64_t points, int64_t state_dim, int64_t action_dim)
    : capacity_(capacity), points_(points), state_dim_(state_dim), action_dim_(action_dim) {
  TORCH_CHECK(capacity > 0 && points >= 0 && state_dim > 0 && action_dim > 0, "DemoReplay: bad dimensions");
  Grow(0);
}

// Storage for at least `rows` rows (doubling, up to the capacity), keeping the kept ones.
void DemoReplay::Grow(int64_t rows) {
  const int64_t have = cloud_.defined() ? cloud_.size(0) : 0;
  if (cloud_.defined() && rows <= have) return;
  const int64_t n = std::min(capacity_, std::max<int64_t>({rows, 2 * have, 256}));
  torch::Tensor c = torch::empty({n, points_, 6}), s = torch::empty({n, state_dim_}), l = torch::empty({n, action_dim_});
  if (size_ > 0) {
    c.narrow(0, 0, size_).copy_(cloud_.narrow(0, 0, size_));
    s.narrow(0, 0, size_).copy_(state_.narrow(0, 0, size_));
    l.narrow(0, 0, size_).copy_(label_.narrow(0, 0, size_));
  }
  cloud_ = c, state_ = s, label_ = l;
}

void DemoReplay::Add(const torch::Tensor& cloud_in, const torch::Tensor& state_in, const torch::Tensor& label_in,
                     const torch::Tensor& keep_in, std::mt19937_64& rng) {
  const int64_t M = state_in.size(0);
  TORCH_CHECK(cloud_in.dim() == 3 && cloud_in.size(0) == M && cloud_in.size(1) == points_ && cloud_in.size(2) == 6 &&
                  state_in.size(1) == state_dim_ && label_in.size(0) == M && label_in.size(1) == action_dim_ &&
                  keep_in.numel() == M,
              "DemoReplay::Add: shapes differ from the replay's");
  const torch::Tensor cloud = cloud_in.to(torch::kCPU).contiguous(), state = state_in.to(torch::kCPU).contiguous();
  const torch::Tensor label = label_in.to(torch::kCPU).contiguous();
  const torch::Tensor keep = (keep_in.to(torch::kCPU).to(torch::kFloat) > 0.5).contiguous();
  const bool* k = keep.data_ptr<bool>();
  for (int64_t m = 0; m < M; ++m) {
    if (!k[m]) continue;
    ++offered_;
    int64_t slot = -1;
    if (size_ < capacity_) {
      Grow(size_ + 1);
      slot = size_++;
    } else {
      const int64_t j = static_cast<int64_t>(rng() % static_cast<uint64_t>(offered_));
      if (j < capacity_) slot = j;  // row m replaces a kept one with probability capacity / offered
    }
    if (slot < 0) continue;
    cloud_[slot].copy_(cloud[m]);
    state_[slot].copy_(state[m]);
    label_[slot].copy_(label[m]);
  }
}

void DemoReplay::Sample(int64_t n, std::mt19937_64& rng, torch::Tensor* cloud, torch::Tensor* state,
                        torch::Tensor* label) const {
  TORCH_CHECK(size_ > 0 && n > 0, "DemoReplay::Sample: the replay is empty");
  std::vector<int64_t> idx(n);
  for (int64_t& i : idx) i = static_cast<int64_t>(rng() % static_cast<uint64_t>(size_));
  const torch::Tensor t = torch::from_blob(idx.data(), {n}, torch::kLong);
  *cloud = cloud_.index_select(0, t);
  *state = state_.index_select(0, t);
  *label = label_.index_select(0, t);
}

void DemoReplay::Save(torch::serialize::OutputArchive* ar) const {
  ar->write("cloud", cloud_.narrow(0, 0, size_).clone());
  ar->write("state", state_.narrow(0, 0, size_).clone());
  ar->write("label", label_.narrow(0, 0, size_).clone());
  ar->write("offered", torch::tensor({offered_}, torch::kLong));
}

absl::Status DemoReplay::Load(torch::serialize::InputArchive* ar) {
  torch::Tensor c, s, l, o;
  try {
    ar->read("cloud", c);
    ar->read("state", s);
    ar->read("label", l);
    ar->read("offered", o);
  } catch (const c10::Error& e) {
    return absl::DataLossError(absl::StrCat("demo replay: ", e.what_without_backtrace()));
  }
  const int64_t n = c.dim() == 3 ? c.size(0) : -1;
  if (n < 0 || n > capacity_ || c.size(1) != points_ || c.size(2) != 6 || s.dim() != 2 || s.size(0) != n ||
      s.size(1) != state_dim_ || l.dim() != 2 || l.size(0) != n || l.size(1) != action_dim_ || o.numel() != 1 ||
      o.item<int64_t>() < n) {
    return absl::DataLossError(absl::StrCat("demo replay: stored shapes do not fit this replay (", n, " rows, capacity ",
                                            capacity_, ")"));
  }
  size_ = 0;
  Grow(n);
  cloud_.narrow(0, 0, n).copy_(c);
  state_.narrow(0, 0, n).copy_(s);
  label_.narrow(0, 0, n).copy_(l);
  size_ = n;
  offered_ = o.item<int64_t>();
  return absl::OkStatus();
}

}  // namespace e2eaff::learner
