# Server unit tests: evaluation arithmetic, the evaluation backend, the
# dashboard's curve store, the shipped run presets (no processes).
e2eaff_test(eval_unit_test
  SOURCES eval_unit_test.cc metrics_series_test.cc seed_statistics_test.cc run_presets_test.cc
  DEPS e2eaff_server e2eaff_eval_metrics
  LABELS server
  TIMEOUT 120)
