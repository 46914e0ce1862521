/* cffi declarations of servo.h (cffi's parser takes no preprocessor
 * includes, so this is kept by hand; the compiler checks it against servo.h
 * when the extension is built).  The struct is partial: Python reaches the
 * other members through the variable table. */
#define SERVO_PTS ...
#define SERVO_OUTPUT_WORDS ...
#define SERVO_SAVE_GUARD ...
#define SERVO_BASE_ADDRESS ...
#define SERVO_SAVE_MODES ...
#define SERVO_DISPLAY_MODES ...

enum { SERVO_OK = 0, SERVO_E_NO_VARIABLE = -1, SERVO_E_BAD_VALUE = -2 };

typedef struct servo_state {
    int32_t pos1;
    int32_t pos2;
    int32_t u1;
    int32_t u2;
    float ref1;
    float ref2;
    float Host_Trigger;
    float User1;
    float User2;
    int32_t VI_faults;
    ...;
} servo_state;

typedef struct servo_core {
    ...;
} servo_core;

#define SERVO_TABLE_WORDS ...

typedef struct servo_var {
    const char *name;
    int kind;
    uint32_t count;
    uint32_t offset;
    double initial;
} servo_var;

typedef struct servo_law_var {
    uint32_t offset;
    double reset;
} servo_law_var;

typedef struct servo_law {
    int32_t flag;
    const char *name;
    const char *key;
    const char *title;
    int32_t from_seed;
    void (*torque)(servo_core *s);
    const servo_law_var *owns;
    uint32_t n_owns;
    const int32_t *display_modes;
    uint32_t n_display_modes;
    const int32_t *save_modes;
    uint32_t n_save_modes;
} servo_law;

void servo_init(servo_state *s);
void servo_init_control(servo_state *s);
void servo_control(servo_state *s);
void servo_tick(servo_state *s, int32_t pos1, int32_t pos2);
void servo_run(servo_state *s, const int32_t *pos, int32_t *u, size_t n);
size_t servo_core_words(void);
int servo_core_word(uint32_t offset);
void servo_core_init(servo_core *c);
void servo_core_bind(servo_core *c, const float *tables, float *output);
void servo_core_load(servo_core *c, const servo_state *s);
void servo_core_store(const servo_core *c, servo_state *s);
void servo_tick_cores(servo_core *cores, size_t n, const int32_t *pos, int32_t *u);
void servo_core_of_state(servo_core *c, servo_state *s); /* load and bind to s's arrays */
void servo_tick_core(servo_core *c, int32_t pos1, int32_t pos2);

size_t servo_words(void);
int servo_var_count(void);
const servo_var *servo_var_at(int index);
int servo_find(const char *name);
uint32_t servo_base_address(void);
int servo_peek(const servo_state *s, uint32_t address, double *value);
int servo_poke(servo_state *s, uint32_t address, double value);
int servo_save_width(int mode);
int servo_save_word(int mode, int index);
int servo_law_count(void);
const servo_law *servo_law_at(int index);
