/*
 * The part of <dlfcn.h> that tests/c_host/host.c uses, on Windows: the C host
 * then loads the win64 library with LoadLibrary as it loads the others with
 * dlopen. Compile with `-I scripts/release/win32`.
 */
#ifndef PHHS_WIN32_DLFCN_H
#define PHHS_WIN32_DLFCN_H

#include <stdio.h>

/* Declared here rather than through <windows.h>, whose macros (ERROR,
 * FIXED, ...) collide with the host's names. */
__declspec(dllimport) void *__stdcall LoadLibraryA(const char *path);
__declspec(dllimport) void *__stdcall GetProcAddress(void *module, const char *name);
__declspec(dllimport) int __stdcall FreeLibrary(void *module);
__declspec(dllimport) int __stdcall GetModuleHandleExA(unsigned long flags, const char *path,
                                                       void **module);
__declspec(dllimport) unsigned long __stdcall GetLastError(void);

#define RTLD_LAZY 0x1
#define RTLD_NOW 0x2
#define RTLD_LOCAL 0x0
#define RTLD_NOLOAD 0x4

static char phhs_dl_message[512];

static const char *phhs_dl_fail(const char *what) {
    snprintf(phhs_dl_message, sizeof phhs_dl_message, "%s failed with Windows error %lu", what,
             (unsigned long)GetLastError());
    return phhs_dl_message;
}

/* RTLD_NOLOAD: a handle only if the library is loaded already; like dlopen,
 * it takes a reference, which dlclose gives back. */
static inline void *dlopen(const char *path, int flags) {
    void *module = NULL;
    phhs_dl_message[0] = '\0';
    if (flags & RTLD_NOLOAD) {
        if (!GetModuleHandleExA(0, path, &module)) module = NULL;
    } else {
        module = LoadLibraryA(path);
        if (!module) phhs_dl_fail("LoadLibrary");
    }
    return module;
}

static inline void *dlsym(void *handle, const char *name) {
    return GetProcAddress(handle, name);
}

/* 0 on success, as dlclose. */
static inline int dlclose(void *handle) {
    if (FreeLibrary(handle)) return 0;
    phhs_dl_fail("FreeLibrary");
    return -1;
}

static inline const char *dlerror(void) {
    return phhs_dl_message[0] ? phhs_dl_message : "no error";
}

#endif
