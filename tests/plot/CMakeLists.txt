dmask_add_test(line_plot_test SRCS line_plot_test.cc DEPS dmask_plot)
dmask_add_test(confusion_plot_test SRCS confusion_plot_test.cc DEPS dmask_plot)
