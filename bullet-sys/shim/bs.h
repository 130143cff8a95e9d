/* bs.h: the C face of beltgrasp's Bullet shim.
 *
 * Everything here is plain C: opaque handles, int indices, arrays of double.
 * No C++ type crosses this header. Every function returns BS_OK (0) or a
 * negative status; on failure bs_last_error() gives the message (thread-local).
 * The world owns every shape, body and multibody it creates; indices stay
 * valid until the object is removed or the world is destroyed.
 *
 * Poses are passed as double[7] = {x, y, z, qx, qy, qz, qw}.
 */
#ifndef BELTGRASP_BS_H
#define BELTGRASP_BS_H

#ifdef __cplusplus
extern "C" {
#endif

#define BS_OK 0
#define BS_ERR_EXCEPTION -1
#define BS_ERR_INVALID -2
#define BS_ERR_NOT_FOUND -3

typedef struct bs_world bs_world;

/* ------------------------------------------------------------------ errors */
/** The last error message of this thread ("" when none). */
const char* bs_last_error(void);

/* ------------------------------------------------------------------- world */
/** World settings. bs_world_default_params fills PyBullet 3.2.7's values. */
typedef struct bs_world_params {
    double gravity[3];             /* m/s^2 */
    double fixed_dt_s;             /* 1/240 */
    int num_solver_iterations;     /* 50 */
    double erp;                    /* 0.2 (m_erp, non-contact) */
    double contact_erp;            /* 0.08 (m_erp2) */
    double friction_erp;           /* 0.2 */
    double linear_slop;            /* 1e-5 */
    double warmstarting_factor;    /* 0.1 */
    double residual_threshold;     /* 1e-7 */
    int split_impulse;             /* 1 */
    double split_impulse_penetration_threshold; /* -0.04 */
    double restitution_velocity_threshold;      /* 0.2 */
    double contact_breaking_threshold;          /* 0.02 (process-wide global) */
    int filter_mode_or;            /* 1: pair collides if (gA&mB)||(gB&mA) */
} bs_world_params;

void bs_world_default_params(bs_world_params* out);
int bs_world_create(const bs_world_params* params, bs_world** out);
void bs_world_destroy(bs_world* world);
int bs_world_set_gravity(bs_world* world, const double gravity[3]);
/** One step of fixed_dt_s, as PyBullet's stepSimulation with 0 substeps:
 * joint damping torques, then btMultiBodyDynamicsWorld::stepSimulation(dt, 0). */
int bs_world_step(bs_world* world);
/** Number of steps taken since creation. */
long long bs_world_step_count(const bs_world* world);

/* ------------------------------------------------------------------ shapes */
int bs_shape_box(bs_world* w, const double half_extents[3], int* out_shape);
int bs_shape_sphere(bs_world* w, double radius, int* out_shape);
/** Implicit btCylinderShapeZ (PyBullet createCollisionShape GEOM_CYLINDER). */
int bs_shape_cylinder_z(bs_world* w, double radius, double height, int* out_shape);
/** btCapsuleShapeZ: radius and the length of the cylindrical part. */
int bs_shape_capsule_z(bs_world* w, double radius, double height, int* out_shape);
/** btConvexHullShape from points (xyz triples), then recalcLocalAabb and
 * optimizeConvexHull, as PyBullet's URDF importer does for mesh hulls. */
int bs_shape_convex_hull(bs_world* w, const double* points_xyz, int num_points, int* out_shape);
/** btStaticPlaneShape: normal and plane constant. */
int bs_shape_plane(bs_world* w, const double normal[3], double constant, int* out_shape);
/** Empty btCompoundShape; children are added with bs_shape_compound_add. */
int bs_shape_compound(bs_world* w, int* out_shape);
int bs_shape_compound_add(bs_world* w, int compound, int child, const double local_pose[7]);
/** Frees a shape that no body, collider or compound uses any more. */
int bs_shape_remove(bs_world* w, int shape);
int bs_shape_set_margin(bs_world* w, int shape, double margin);
int bs_shape_margin(const bs_world* w, int shape, double* out_margin);
/** Local inertia diagonal of the shape for a mass (Bullet's calculateLocalInertia). */
int bs_shape_local_inertia(const bs_world* w, int shape, double mass, double out_inertia[3]);
/** Local AABB at the identity transform (includes margins). */
int bs_shape_aabb(const bs_world* w, int shape, double out_min[3], double out_max[3]);

/* ----------------------------------------------------------- contact material */
/** Contact material of a collision object (rigid body or multibody link). */
typedef struct bs_material {
    double lateral_friction;   /* 0.5 */
    double rolling_friction;   /* 0 */
    double spinning_friction;  /* 0 */
    double restitution;        /* 0 */
    double contact_stiffness;  /* <= 0: not set (rigid contact) */
    double contact_damping;    /* used only when stiffness > 0 */
    int friction_anchor;       /* 0 */
} bs_material;

/* ------------------------------------------------------------ rigid bodies */
#define BS_BODY_DYNAMIC 0
#define BS_BODY_STATIC 1
#define BS_BODY_KINEMATIC 2

typedef struct bs_rigid_desc {
    int shape;
    int kind;                 /* BS_BODY_* */
    double mass;              /* kg; ignored for static and kinematic */
    double inertia[3];        /* local inertia diagonal; all <0: from the shape */
    double pose[7];           /* world pose of the centre of mass */
    bs_material material;
    double linear_damping;    /* 0 */
    double angular_damping;   /* 0 */
    int group;                /* <0: Bullet default for the kind */
    int mask;                 /* used only when group >= 0 */
} bs_rigid_desc;

int bs_body_create(bs_world* w, const bs_rigid_desc* desc, int* out_body);
int bs_body_remove(bs_world* w, int body);
int bs_body_pose(const bs_world* w, int body, double out_pose[7]);
int bs_body_set_pose(bs_world* w, int body, const double pose[7]);
/** Moves a body without any velocity: pose, interpolation pose, zero
 * velocities (a kinematic body jumps instead of sweeping). */
int bs_body_teleport(bs_world* w, int body, const double pose[7]);
/** Linear and angular velocity (world frame) into out[6]. */
int bs_body_velocity(const bs_world* w, int body, double out_vel[6]);
int bs_body_set_velocity(bs_world* w, int body, const double vel[6]);
int bs_body_set_material(bs_world* w, int body, const bs_material* m);
int bs_body_mass_inertia(const bs_world* w, int body, double* out_mass, double out_inertia[3]);
int bs_body_apply_force(bs_world* w, int body, const double force[3], const double world_point[3]);

/* -------------------------------------------------------------- multibodies */
#define BS_JOINT_REVOLUTE 0
#define BS_JOINT_PRISMATIC 1
#define BS_JOINT_FIXED 2

typedef struct bs_link_desc {
    int joint_type;                  /* BS_JOINT_* */
    int parent;                      /* -1: base */
    double mass;
    double inertia[3];
    double rot_parent_to_this[4];    /* quaternion xyzw */
    double axis[3];                  /* in this link's COM frame */
    double parent_com_to_pivot[3];   /* in the parent's COM frame */
    double pivot_to_com[3];          /* in this link's COM frame */
    int disable_parent_collision;
    double joint_damping;            /* applied as -d*qdot before each step */
    double joint_friction;           /* stored only (PyBullet: no effect) */
    double lower, upper;             /* lower <= upper adds a limit constraint */
    double max_force, max_velocity;  /* stored only */
} bs_link_desc;

/** Starts a multibody; links are described with bs_mb_setup_link, colliders
 * attached with bs_mb_add_collider, then bs_mb_finalize adds it to the world. */
int bs_mb_create(bs_world* w, int num_links, double base_mass, const double base_inertia[3],
                 int fixed_base, int* out_mb);
int bs_mb_setup_link(bs_world* w, int mb, int link, const bs_link_desc* desc);
/** Collider for a link (-1: base): shape, material, collision filter
 * (group < 0: PyBullet's defaults) and the world pose it is inserted into the
 * broadphase at (PyBullet: the URDF link frame at q = 0; NULL: identity). */
int bs_mb_add_collider(bs_world* w, int mb, int link, int shape, const bs_material* m,
                       int group, int mask, const double initial_pose[7]);
/** Finalizes: self-collision flag, base COM pose, forward kinematics, adds the
 * multibody, its joint limits (max impulse 100) and PyBullet's default motors
 * (maxImpulse 1, kd 1, target velocity 0). */
int bs_mb_finalize(bs_world* w, int mb, int self_collision, const double base_com_pose[7]);
int bs_mb_remove(bs_world* w, int mb);
int bs_mb_num_links(const bs_world* w, int mb, int* out_n);
int bs_mb_joint_positions(const bs_world* w, int mb, double* out_q, int n);
int bs_mb_joint_velocities(const bs_world* w, int mb, double* out_qd, int n);
/** resetJointState for every link with one dof (n = number of links; values
 * of fixed links ignored). Velocities may be NULL (zero). Then forward
 * kinematics, collider transforms and broadphase AABBs, as PyBullet. */
int bs_mb_reset_joints(bs_world* w, int mb, const double* q, const double* qd, int n);
/** resetJointState of one link (PyBullet's per-joint call, same refresh). */
int bs_mb_reset_joint(bs_world* w, int mb, int link, double q, double qd);
/** World pose of each link's centre-of-mass frame from the last forward
 * kinematics, index 0 = base, then links: out has 7*(n+1) doubles. */
int bs_mb_link_com_poses(const bs_world* w, int mb, double* out_poses, int num_links_plus_base);
/** Recompute forward kinematics from the current joint positions. */
int bs_mb_forward_kinematics(bs_world* w, int mb);

/* Motor modes, PyBullet's values. */
#define BS_CONTROL_VELOCITY 0
#define BS_CONTROL_POSITION 2

/** One motor command per link in `links` (length n): PyBullet's
 * setJointMotorControlArray. Position targets are clamped to the link's
 * limits when lower <= upper; max impulse = force * dt. */
int bs_mb_motor_control(bs_world* w, int mb, int mode, const int* links, int n,
                        const double* target_q, const double* target_qd,
                        const double* kp, const double* kd, const double* max_force);
/** Motor impulses of the last step divided by dt (N or N m), per link (n). */
int bs_mb_motor_forces(const bs_world* w, int mb, double* out_force, int n);

/* ----------------------------------------------------------------- queries */
/** A body id is (kind, index): kind 0 rigid body, 1 multibody. link -1 = base. */
typedef struct bs_contact {
    int kind_a, body_a, link_a;
    int kind_b, body_b, link_b;
    double position_on_a[3];
    double position_on_b[3];
    double normal_on_b[3];     /* from B towards A */
    double distance;           /* < 0: penetration */
    double normal_force;       /* applied impulse / dt */
    double lateral_friction1;
    double lateral_dir1[3];
    double lateral_friction2;
    double lateral_dir2[3];
} bs_contact;

/** Contact points of the last step, in dispatcher order (PyBullet's
 * getContactPoints): writes up to cap entries, returns the total in *out_n. */
int bs_contacts(const bs_world* w, bs_contact* out, int cap, int* out_n);

/** Closest points between two collision objects within max_distance
 * (PyBullet's getClosestPoints). A object: (kind, body, link). */
int bs_closest_points(bs_world* w, int kind_a, int body_a, int link_a,
                      int kind_b, int body_b, int link_b, double max_distance,
                      bs_contact* out, int cap, int* out_n);

typedef struct bs_ray_hit {
    int hit;                 /* 0: nothing hit */
    int kind, body, link;
    double fraction;
    double position[3];
    double normal[3];
} bs_ray_hit;

int bs_ray_test(const bs_world* w, const double from[3], const double to[3], bs_ray_hit* out);

#ifdef __cplusplus
}
#endif
#endif
