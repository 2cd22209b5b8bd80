// LD_PRELOAD shim: once the file named by DIEHOLD_TRIGGER exists, the first thread that takes a process-shared
// mutex (glibc: __kind & 128, PTHREAD_MUTEX_PSHARED_BIT) kills its process with SIGKILL while holding it - a
// reader killed inside Fast DDS's shared-memory port lock, deterministically.
#define _GNU_SOURCE
#include <dlfcn.h>
#include <pthread.h>
#include <signal.h>
#include <stdlib.h>
#include <unistd.h>
#include <string.h>

static int (*real_lock)(pthread_mutex_t *) = 0;
static int (*real_timedlock)(pthread_mutex_t *, const struct timespec *) = 0;
static int armed(void) {
    const char *f = getenv("DIEHOLD_TRIGGER");
    return f && access(f, F_OK) == 0;
}
static void maybe_die(pthread_mutex_t *m) {
    if ((m->__data.__kind & 128) && armed()) {
        const char msg[] = "diehold: SIGKILL while holding a process-shared mutex\n";
        write(2, msg, sizeof msg - 1);
        kill(getpid(), SIGKILL);
    }
}
int pthread_mutex_lock(pthread_mutex_t *m) {
    if (!real_lock) real_lock = dlsym(RTLD_NEXT, "pthread_mutex_lock");
    int r = real_lock(m);
    if (r == 0) maybe_die(m);
    return r;
}
int pthread_mutex_timedlock(pthread_mutex_t *m, const struct timespec *t) {
    if (!real_timedlock) real_timedlock = dlsym(RTLD_NEXT, "pthread_mutex_timedlock");
    int r = real_timedlock(m, t);
    if (r == 0) maybe_die(m);
    return r;
}
