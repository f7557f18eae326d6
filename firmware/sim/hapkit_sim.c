/*
 * hapkit_sim: the Hapkit firmware core (firmware/hapkit/hk_core.c) on a simulated paddle
 * (paddle.c), ticking at 1 kHz against the wall clock, talking over a pty or UDP loopback.
 *
 * The link can be made worse: a delay on each direction, a uniform jitter, random frame drops,
 * and a stall (nothing passes either way for a while). On start it prints one JSON line:
 *   {"url": "serial:///dev/pts/N" | "udp://127.0.0.1:PORT", "pid": N, "transport": "..."}
 * and at exit one JSON line of counters on stderr. Units: s, ms, m, kg, N.
 *
 * Usage: hapkit_sim [--transport pty|udp] [--port P] [--delay-ms D] [--delay-down-ms D]
 *   [--jitter-ms J] [--drop P] [--stall-at S --stall-ms M] [--duration S] [--seed N]
 *   [--mass KG] [--damping NS_M] [--res M] [--push N] [--hand-k N_M] [--hand-b NS_M]
 *   [--hand-x0 M] [--hand-amp M] [--hand-freq HZ] [--x0 M] [--max-force N]
 *   [--max-stiffness N_M] [--watchdog-us US]
 */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "../hapkit/hk_core.h"
#include "paddle.h"

#define LINE_CAP 4096
#define PIECE 64

typedef struct {
    int64_t due_ns;
    uint8_t n;
    uint8_t b[PIECE];
} piece_t;

typedef struct {
    piece_t q[LINE_CAP];
    int head, len;
    int64_t last_due;
    long dropped, passed, overflow;
} line_t;

static volatile sig_atomic_t stop_flag = 0;
static void on_signal(int sig) { (void)sig; stop_flag = 1; }

static uint64_t rng_state = 88172645463325252ull;
static double urand(void) {
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return (double)(rng_state >> 11) / 9007199254740992.0;
}

static int64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

typedef struct {
    double delay_ms, delay_down_ms, jitter_ms, drop, stall_at, stall_ms;
} impair_t;

static int stalled(const impair_t *im, int64_t t_ns) {
    double t = (double)t_ns * 1e-9;
    return im->stall_ms > 0.0 && t >= im->stall_at && t < im->stall_at + im->stall_ms * 1e-3;
}

/* a piece enters the line: dropped, or due after the delay and jitter (order kept) */
static void line_push(line_t *l, const uint8_t *b, size_t n, int64_t t_ns, double delay_ms,
                      const impair_t *im) {
    if (n == 0) return;
    if (stalled(im, t_ns) || (im->drop > 0.0 && urand() < im->drop)) {
        ++l->dropped;
        return;
    }
    if (l->len >= LINE_CAP) {
        ++l->overflow;
        return;
    }
    int64_t due = t_ns + (int64_t)((delay_ms + im->jitter_ms * urand()) * 1e6);
    if (due < l->last_due) due = l->last_due;
    l->last_due = due;
    piece_t *p = &l->q[(l->head + l->len) % LINE_CAP];
    p->due_ns = due;
    p->n = (uint8_t)(n > PIECE ? PIECE : n);
    memcpy(p->b, b, p->n);
    ++l->len;
}

static piece_t *line_due(line_t *l, int64_t t_ns) {
    if (l->len == 0 || l->q[l->head].due_ns > t_ns) return NULL;
    piece_t *p = &l->q[l->head];
    l->head = (l->head + 1) % LINE_CAP;
    --l->len;
    ++l->passed;
    return p;
}

static double arg_d(int argc, char **argv, const char *name, double dflt) {
    for (int i = 1; i + 1 < argc; ++i)
        if (strcmp(argv[i], name) == 0) return atof(argv[i + 1]);
    return dflt;
}
static const char *arg_s(int argc, char **argv, const char *name, const char *dflt) {
    for (int i = 1; i + 1 < argc; ++i)
        if (strcmp(argv[i], name) == 0) return argv[i + 1];
    return dflt;
}

static line_t up, down; /* device -> host, host -> device */
static hk_t hk;
static paddle_t pad;

int main(int argc, char **argv) {
    const char *transport = arg_s(argc, argv, "--transport", "pty");
    impair_t im;
    im.delay_ms = arg_d(argc, argv, "--delay-ms", 0.0);
    im.delay_down_ms = arg_d(argc, argv, "--delay-down-ms", 0.0);
    im.jitter_ms = arg_d(argc, argv, "--jitter-ms", 0.0);
    im.drop = arg_d(argc, argv, "--drop", 0.0);
    im.stall_at = arg_d(argc, argv, "--stall-at", 0.0);
    im.stall_ms = arg_d(argc, argv, "--stall-ms", 0.0);
    double duration = arg_d(argc, argv, "--duration", 0.0);
    uint64_t seed = (uint64_t)arg_d(argc, argv, "--seed", 1.0);
    rng_state ^= seed * 0x9E3779B97F4A7C15ull;

    hk_config_t cfg;
    hk_default_config(&cfg);
    cfg.max_force = (float)arg_d(argc, argv, "--max-force", cfg.max_force);
    cfg.max_stiffness = (float)arg_d(argc, argv, "--max-stiffness", cfg.max_stiffness);
    cfg.watchdog_us = (uint16_t)arg_d(argc, argv, "--watchdog-us", cfg.watchdog_us);
    paddle_default(&pad);
    pad.m = arg_d(argc, argv, "--mass", pad.m);
    pad.b = arg_d(argc, argv, "--damping", pad.b);
    pad.res = arg_d(argc, argv, "--res", pad.res);
    pad.push = arg_d(argc, argv, "--push", 0.0);
    pad.k_h = arg_d(argc, argv, "--hand-k", 0.0);
    pad.b_h = arg_d(argc, argv, "--hand-b", 0.0);
    pad.x0 = arg_d(argc, argv, "--hand-x0", 0.0);
    pad.amp = arg_d(argc, argv, "--hand-amp", 0.0);
    pad.freq = arg_d(argc, argv, "--hand-freq", 0.0);
    pad.x = arg_d(argc, argv, "--x0", 0.0);
    cfg.resolution = (float)(pad.res > 0.0 ? pad.res : 1e-7);
    hk_init(&hk, &cfg);

    int fd = -1, slave = -1, is_udp = strcmp(transport, "udp") == 0;
    struct sockaddr_in peer;
    socklen_t peer_len = 0;
    char url[256];
    if (is_udp) {
        fd = socket(AF_INET, SOCK_DGRAM, 0);
        struct sockaddr_in a;
        memset(&a, 0, sizeof(a));
        a.sin_family = AF_INET;
        a.sin_port = htons((uint16_t)arg_d(argc, argv, "--port", 0.0));
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        if (fd < 0 || bind(fd, (struct sockaddr *)&a, sizeof(a)) != 0) {
            perror("hapkit_sim: udp bind");
            return 1;
        }
        socklen_t al = sizeof(a);
        getsockname(fd, (struct sockaddr *)&a, &al);
        snprintf(url, sizeof(url), "udp://127.0.0.1:%d", (int)ntohs(a.sin_port));
    } else if (strcmp(transport, "pty") == 0) {
        fd = posix_openpt(O_RDWR | O_NOCTTY);
        if (fd < 0 || grantpt(fd) != 0 || unlockpt(fd) != 0) {
            perror("hapkit_sim: pty");
            return 1;
        }
        const char *name = ptsname(fd);
        slave = open(name, O_RDWR | O_NOCTTY); /* held open: the master never sees EIO */
        struct termios tio;
        if (slave >= 0 && tcgetattr(slave, &tio) == 0) {
            cfmakeraw(&tio);
            tcsetattr(slave, TCSANOW, &tio);
        }
        snprintf(url, sizeof(url), "serial://%s", name);
    } else {
        fprintf(stderr, "hapkit_sim: --transport must be pty or udp, got %s\n", transport);
        return 2;
    }
    fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
    signal(SIGTERM, on_signal);
    signal(SIGINT, on_signal);
    printf("{\"url\": \"%s\", \"pid\": %d, \"transport\": \"%s\"}\n", url, (int)getpid(),
           is_udp ? "udp" : "serial");
    fflush(stdout);

    const int64_t T_ns = (int64_t)cfg.T_us * 1000;
    const double T = (double)cfg.T_us * 1e-6;
    int64_t t0 = now_ns(), next = t0 + T_ns;
    long ticks = 0, overruns = 0, late = 0, bytes_in = 0;
    float f = 0.0f;
    uint8_t buf[512], frame[HK_WIRE + 8];
    int done = 0;
    while (!stop_flag && !done) {
        struct timespec ts = {(time_t)(next / 1000000000LL), (long)(next % 1000000000LL)};
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL);
        int64_t now = now_ns();
        if (now - next > 1000 * T_ns) { /* held up for over a second: drop that time */
            overruns += (long)((now - next) / T_ns);
            next = now;
        }
        /* the link runs on the wall clock (its delays, jitter and stall are wall time) */
        const int64_t t_wall = now - t0;
        /* host -> link */
        for (;;) {
            ssize_t n;
            if (is_udp) {
                struct sockaddr_in src;
                socklen_t sl = sizeof(src);
                n = recvfrom(fd, buf, sizeof(buf), 0, (struct sockaddr *)&src, &sl);
                if (n > 0) {
                    peer = src;
                    peer_len = sl;
                }
            } else {
                n = read(fd, buf, sizeof(buf));
            }
            if (n <= 0) break;
            bytes_in += n;
            for (ssize_t i = 0; i < n; i += PIECE) {
                size_t k = (size_t)(n - i) < PIECE ? (size_t)(n - i) : PIECE;
                line_push(&down, buf + i, k, t_wall, im.delay_down_ms, &im);
            }
        }
        /* every tick that is due: back to back when the process was held up, so that the
           device's time (its tick count, what its watchdog counts) keeps pace with the wall
           clock */
        while (next <= now) {
            if (duration > 0.0 && (double)(next - t0) * 1e-9 >= duration) {
                done = 1;
                break;
            }
            if (now - next > T_ns) ++late;
            piece_t *p;
            while ((p = line_due(&down, t_wall)) != NULL) hk_rx(&hk, p->b, p->n);
            paddle_step(&pad, (double)f, T);
            f = hk_tick(&hk, (float)paddle_read(&pad), 0);
            ++ticks;
            size_t n = hk_tx(&hk, frame, sizeof(frame));
            line_push(&up, frame, n, t_wall, im.delay_ms, &im);
            while ((p = line_due(&up, t_wall)) != NULL) {
                if (is_udp) {
                    if (peer_len) sendto(fd, p->b, p->n, 0, (struct sockaddr *)&peer, peer_len);
                } else if (write(fd, p->b, p->n) < 0) {
                    ++up.overflow; /* the pty's buffer is full: the frame is lost */
                }
            }
            next += T_ns;
        }
    }
    fprintf(stderr,
            "{\"ticks\": %ld, \"late_ticks\": %ld, \"overruns\": %ld, \"bytes_in\": %ld, "
            "\"frames_ok\": %u, \"frames_bad\": %u, \"up_dropped\": %ld, \"down_dropped\": %ld, "
            "\"up_overflow\": %ld, \"fault\": %u}\n",
            ticks, late, overruns, bytes_in, (unsigned)hk.n_ok, (unsigned)hk.n_bad, up.dropped,
            down.dropped, up.overflow, (unsigned)hk.fault);
    if (slave >= 0) close(slave);
    close(fd);
    return 0;
}
