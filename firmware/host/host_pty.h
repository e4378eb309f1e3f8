/* A pseudo-terminal for a rig served on the host (host_rig.cpp, simavr/rig_simavr.c): the
 * master end, non-blocking, returned; the slave end raw and kept open (the host may close and
 * reopen it); "pty PATH" printed on stdout first. Exits with status 2 if none can be made. */
#ifndef HOST_PTY_H
#define HOST_PTY_H

#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <termios.h>
#include <unistd.h>

static inline int host_open_pty(const char *who)
{
    int master = posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0) {
        fprintf(stderr, "%s: pty: ", who);
        perror("");
        exit(2);
    }
    const char *name = ptsname(master);
    int slave = open(name, O_RDWR | O_NOCTTY);
    struct termios tio;
    tcgetattr(slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    printf("pty %s\n", name);
    fflush(stdout);
    return master;
}

#endif
