/* A stand-in for Kinova.API.USBCommandLayerUbuntu.so, for tests without an arm.
 *
 * It exports the functions drivers/jaco/sdk.py uses, with the structure layouts of
 * KinovaTypes.h (written here independently from the header's field lists), and records every
 * call: function name, CLOCK_MONOTONIC time, the calling thread and, for trajectory points and
 * devices passed by value, their fields. Tests read the records back with stub_count/stub_get
 * and steer it with stub_set_result (return codes), stub_add_device and stub_set_readings.
 * Built by tests/drivers/test_jaco.py with gcc into a temporary folder.
 *
 * Like the real command layer, InitAPI loads the comm layer only on the way to success: when it
 * returns one of the codes of a failed load (ERROR_LOAD_COMM_DLL 2002, a missing comm layer
 * function 2006-2015 or 2102, ERROR_INIT_API 2001, ERROR_SEMAPHORE_FAILED 2012) the comm layer is
 * not loaded, and every later call but CloseAPI would dereference its null function pointers
 * (the real library segfaults there). The stub counts those calls instead (stub_unsafe_calls).
 * Codes of the comm layer itself (e.g. ERROR_NO_DEVICE_FOUND 1015) leave it loaded.
 *
 * For a whole process (`cableplug serve` in a subprocess) the stub is steered by environment:
 * KINOVA_STUB_RESULTS="InitAPI=2002,GetDevices=1015" sets return codes at load time, and with
 * KINOVA_STUB_SEGFAULT=1 an unsafe call raises SIGSEGV, as the real library does;
 * KINOVA_STUB_COMM_MISSING=1 leaves the comm layer unloaded whatever InitAPI returns (a broken
 * SDK, to test that a crash inside it is contained).
 */
#define _GNU_SOURCE
#include <pthread.h>
#include <signal.h>
#include <stdlib.h>
#include <stddef.h>
#include <string.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

typedef struct { float a[7]; } AngularInfo;
typedef struct { float X, Y, Z, ThetaX, ThetaY, ThetaZ; } CartesianInfo;
typedef struct { float f[3]; } FingersPosition;
typedef struct { AngularInfo Actuators; FingersPosition Fingers; } AngularPosition;
typedef struct { CartesianInfo Coordinates; FingersPosition Fingers; } CartesianPosition;
typedef struct {
    int Type; float Delay; CartesianInfo CartesianPosition; AngularInfo Actuators;
    int HandMode; FingersPosition Fingers;
} UserPosition;
typedef struct { float p[9]; } Limitation;
typedef struct {
    UserPosition Position; int LimitationsActive; int SynchroType; Limitation Limitations;
} TrajectoryPoint;
typedef struct {
    char SerialNumber[20]; char Model[20];
    int VersionMajor, VersionMinor, VersionRelease, DeviceType, DeviceID;
} KinovaDevice;

typedef struct {
    char name[32];
    long long t_ns;
    long long tid;
    int pos_type;
    float delay;
    float actuators[7];
    int hand_mode;
    float fingers[3];
    int limitations_active;
    int synchro_type;
    char serial[20];
} Record;

#define MAX_RECORDS 200000
#define MAX_RESULTS 32
#define MAX_DEVICES 20

static Record records[MAX_RECORDS];
static int n_records = 0;
static struct { char name[32]; int code; } results[MAX_RESULTS];
static int n_results = 0;
static KinovaDevice devices[MAX_DEVICES];
static int n_devices = 0;
static AngularPosition position_reading, velocity_reading;
static pthread_mutex_t mutex = PTHREAD_MUTEX_INITIALIZER;
static int comm_loaded = 0;
static int unsafe_calls = 0;
static int segfault_on_unsafe = 0;
static int comm_missing = 0;
void stub_set_result(const char *name, int code);

static long long now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static Record start(const char *name) {
    Record r;
    memset(&r, 0, sizeof r);
    strncpy(r.name, name, sizeof r.name - 1);
    r.t_ns = now_ns();
    r.tid = (long long)syscall(SYS_gettid);
    return r;
}

static void commit(const Record *r) {
    pthread_mutex_lock(&mutex);
    if (n_records < MAX_RECORDS) records[n_records++] = *r;
    pthread_mutex_unlock(&mutex);
}

static int result_of(const char *name) {
    for (int i = 0; i < n_results; i++)
        if (strcmp(results[i].name, name) == 0) return results[i].code;
    return 1; /* NO_ERROR_KINOVA */
}

/* A call that needs the comm layer: counted as unsafe when InitAPI did not load it. */
static void needs_comm(void) {
    pthread_mutex_lock(&mutex);
    if (!comm_loaded) unsafe_calls++;
    pthread_mutex_unlock(&mutex);
    if (!comm_loaded && segfault_on_unsafe) raise(SIGSEGV);
}

/* KINOVA_STUB_RESULTS="Name=code,..." and KINOVA_STUB_SEGFAULT, read when the library loads. */
__attribute__((constructor)) static void from_environment(void) {
    const char *spec = getenv("KINOVA_STUB_RESULTS");
    const char *crash = getenv("KINOVA_STUB_SEGFAULT");
    const char *missing = getenv("KINOVA_STUB_COMM_MISSING");
    segfault_on_unsafe = crash != NULL && crash[0] == '1';
    comm_missing = missing != NULL && missing[0] == '1';
    if (spec == NULL) return;
    char buf[512];
    strncpy(buf, spec, sizeof buf - 1);
    buf[sizeof buf - 1] = 0;
    for (char *item = strtok(buf, ","); item != NULL; item = strtok(NULL, ",")) {
        char *eq = strchr(item, '=');
        if (eq == NULL) continue;
        *eq = 0;
        stub_set_result(item, atoi(eq + 1));
    }
}

static int load_failed(int code) {
    return code == 2001 || code == 2002 || (code >= 2006 && code <= 2015) || code == 2102;
}

static int plain(const char *name) {
    needs_comm();
    Record r = start(name);
    commit(&r);
    return result_of(name);
}

static int point(const char *name, TrajectoryPoint p) {
    needs_comm();
    Record r = start(name);
    r.pos_type = p.Position.Type;
    r.delay = p.Position.Delay;
    memcpy(r.actuators, p.Position.Actuators.a, sizeof r.actuators);
    r.hand_mode = p.Position.HandMode;
    memcpy(r.fingers, p.Position.Fingers.f, sizeof r.fingers);
    r.limitations_active = p.LimitationsActive;
    r.synchro_type = p.SynchroType;
    commit(&r);
    return result_of(name);
}

/* ---- the SDK's functions ---- */
int InitAPI(void) {
    Record r = start("InitAPI");
    commit(&r);
    int code = result_of("InitAPI");
    comm_loaded = !load_failed(code) && !comm_missing;
    return code;
}

int CloseAPI(void) { /* safe in any state: it closes the comm layer only when loaded */
    Record r = start("CloseAPI");
    commit(&r);
    comm_loaded = 0;
    return result_of("CloseAPI");
}
int RefresDevicesList(void) { return plain("RefresDevicesList"); }
int StartControlAPI(void) { return plain("StartControlAPI"); }
int StopControlAPI(void) { return plain("StopControlAPI"); }
int InitFingers(void) { return plain("InitFingers"); }
int EraseAllTrajectories(void) { return plain("EraseAllTrajectories"); }
int SendAdvanceTrajectory(TrajectoryPoint p) { return point("SendAdvanceTrajectory", p); }
int SendBasicTrajectory(TrajectoryPoint p) { return point("SendBasicTrajectory", p); }

int GetDevices(KinovaDevice list[MAX_DEVICES], int *result) {
    needs_comm();
    Record r = start("GetDevices");
    commit(&r);
    memcpy(list, devices, sizeof(KinovaDevice) * n_devices);
    *result = result_of("GetDevices");
    return n_devices;
}

int SetActiveDevice(KinovaDevice device) {
    needs_comm();
    Record r = start("SetActiveDevice");
    memcpy(r.serial, device.SerialNumber, sizeof r.serial);
    r.synchro_type = device.DeviceID; /* reused field: the device id came through by value */
    commit(&r);
    return result_of("SetActiveDevice");
}

int GetAngularPosition(AngularPosition *out) {
    needs_comm();
    Record r = start("GetAngularPosition");
    commit(&r);
    *out = position_reading;
    return result_of("GetAngularPosition");
}

int GetAngularVelocity(AngularPosition *out) {
    needs_comm();
    Record r = start("GetAngularVelocity");
    commit(&r);
    *out = velocity_reading;
    return result_of("GetAngularVelocity");
}

/* ---- test controls ---- */
void stub_reset(void) {
    pthread_mutex_lock(&mutex);
    n_records = n_results = n_devices = 0;
    comm_loaded = unsafe_calls = 0;
    memset(&position_reading, 0, sizeof position_reading);
    memset(&velocity_reading, 0, sizeof velocity_reading);
    pthread_mutex_unlock(&mutex);
}

void stub_set_result(const char *name, int code) {
    for (int i = 0; i < n_results; i++)
        if (strcmp(results[i].name, name) == 0) { results[i].code = code; return; }
    if (n_results < MAX_RESULTS) {
        strncpy(results[n_results].name, name, 31);
        results[n_results++].code = code;
    }
}

void stub_add_device(const char *serial, int device_id) {
    if (n_devices >= MAX_DEVICES) return;
    KinovaDevice *d = &devices[n_devices++];
    memset(d, 0, sizeof *d);
    strncpy(d->SerialNumber, serial, 19);
    strncpy(d->Model, "Jaco2", 19);
    d->DeviceID = device_id;
}

void stub_set_readings(const float angles_deg[7], const float speeds_degps[7],
                       const float fingers[3]) {
    memcpy(position_reading.Actuators.a, angles_deg, sizeof(float) * 7);
    memcpy(position_reading.Fingers.f, fingers, sizeof(float) * 3);
    memcpy(velocity_reading.Actuators.a, speeds_degps, sizeof(float) * 7);
}

int stub_unsafe_calls(void) {
    pthread_mutex_lock(&mutex);
    int n = unsafe_calls;
    pthread_mutex_unlock(&mutex);
    return n;
}

int stub_count(void) {
    pthread_mutex_lock(&mutex);
    int n = n_records;
    pthread_mutex_unlock(&mutex);
    return n;
}

void stub_get(int i, Record *out) {
    pthread_mutex_lock(&mutex);
    *out = records[i];
    pthread_mutex_unlock(&mutex);
}

int stub_sizeof(const char *name) {
    if (!strcmp(name, "AngularInfo")) return sizeof(AngularInfo);
    if (!strcmp(name, "CartesianInfo")) return sizeof(CartesianInfo);
    if (!strcmp(name, "FingersPosition")) return sizeof(FingersPosition);
    if (!strcmp(name, "AngularPosition")) return sizeof(AngularPosition);
    if (!strcmp(name, "CartesianPosition")) return sizeof(CartesianPosition);
    if (!strcmp(name, "UserPosition")) return sizeof(UserPosition);
    if (!strcmp(name, "Limitation")) return sizeof(Limitation);
    if (!strcmp(name, "TrajectoryPoint")) return sizeof(TrajectoryPoint);
    if (!strcmp(name, "KinovaDevice")) return sizeof(KinovaDevice);
    return -1;
}

int stub_offsetof(const char *name) {
    if (!strcmp(name, "UserPosition.Actuators")) return offsetof(UserPosition, Actuators);
    if (!strcmp(name, "UserPosition.HandMode")) return offsetof(UserPosition, HandMode);
    if (!strcmp(name, "UserPosition.Fingers")) return offsetof(UserPosition, Fingers);
    if (!strcmp(name, "TrajectoryPoint.LimitationsActive"))
        return offsetof(TrajectoryPoint, LimitationsActive);
    if (!strcmp(name, "TrajectoryPoint.Limitations"))
        return offsetof(TrajectoryPoint, Limitations);
    if (!strcmp(name, "KinovaDevice.DeviceID")) return offsetof(KinovaDevice, DeviceID);
    return -1;
}
