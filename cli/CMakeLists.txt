# visa::cli: the command line's plumbing (command table, flags, progress bar, interrupts), on
# core only. Included only by app/ and by the mains of tools and benchmarks: libraries report
# progress and take stop requests through core/job_control.h, which the bar implements.
visa_library(NAME visa_cli ALIAS cli SOURCES flags.cc flag_renames.cc progress_bar.cc interrupt.cc
  errors.cc PUBLIC visa::core)

visa_test(NAME cli_test SOURCES flags_test.cc errors_test.cc progress_bar_test.cc LIBS visa::cli)
