/*
 * The part of <unistd.h> that tests/c_host/host.c uses, on Windows: the page
 * size for the resident-set figure, which the host only computes when
 * /proc/self/statm exists (never on Windows).
 */
#ifndef PHHS_WIN32_UNISTD_H
#define PHHS_WIN32_UNISTD_H

#define _SC_PAGESIZE 30

static inline long sysconf(int name) {
    return name == _SC_PAGESIZE ? 4096L : -1L;
}

#endif
