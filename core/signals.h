// SIGINT / SIGTERM -> a stop flag that service loops poll between handle() timeouts.
// install_stop_handlers() once in main; stop_requested() is async-signal-safe to set and
// thread-safe to read.
#pragma once

namespace lane {

void install_stop_handlers();
bool stop_requested();
void request_stop();  // for tests and for services stopping themselves
int stop_signal();    // the signal that requested the stop, 0 if none

}  // namespace lane
