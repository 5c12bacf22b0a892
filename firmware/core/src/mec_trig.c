/*
 * mec_trig.c - sin and cos of a binary angle (contract in mec_fix.h).
 *
 * Method. The top two bits of the angle are the quadrant, so the reduction to the first
 * quadrant is exact: no multiplication by pi/2 and no rounding happen before the table look-up,
 * and the quadrant edges (0, +-90 deg, 180 deg) are table entries, not a limit of a polynomial.
 * (A fixed-point cosine that reduces by arithmetic and interpolates across the quadrant edge
 * can break near -90 deg; this one cannot.) Within the quadrant the nearest of 257 table points
 * x0 = k pi / 512 is taken, and with the offset delta (|delta| <= pi / 1024):
 *
 *   sin(x0 + delta) = s0 + delta (c0 - delta (s0 + delta c0 / 3) / 2) + O(delta^4 / 24)
 *   cos(x0 + delta) = c0 - delta (s0 + delta (c0 - delta s0 / 3) / 2) + O(delta^4 / 24)
 *
 * with s0 = sin x0 and c0 = cos x0 = sin(pi/2 - x0) from the same table. The remainder is below
 * 4e-12; what is left is the rounding of the table (1/2 unit of 2^-30) and of the products,
 * below 3e-9 in all. The table entry k is round(sin(k pi / 512) * 2^30), generated from libm
 * and checked entry by entry by the exhaustive test.
 */
#define MEC_FIX_INLINE 1
#include "mecanum/mec_fix.h"

static const int32_t mec_sin_table_q30[257] = {
    0, 6588356, 13176464, 19764076, 26350943, 32936819,
    39521455, 46104602, 52686014, 59265442, 65842639, 72417357,
    78989349, 85558366, 92124163, 98686491, 105245103, 111799753,
    118350194, 124896179, 131437462, 137973796, 144504935, 151030634,
    157550647, 164064728, 170572633, 177074115, 183568930, 190056834,
    196537583, 203010932, 209476638, 215934457, 222384147, 228825464,
    235258165, 241682010, 248096755, 254502159, 260897982, 267283981,
    273659918, 280025552, 286380643, 292724951, 299058239, 305380268,
    311690799, 317989595, 324276419, 330551034, 336813204, 343062693,
    349299266, 355522689, 361732726, 367929144, 374111709, 380280190,
    386434353, 392573967, 398698801, 404808624, 410903207, 416982319,
    423045732, 429093217, 435124548, 441139496, 447137835, 453119340,
    459083786, 465030947, 470960600, 476872522, 482766489, 488642281,
    494499676, 500338453, 506158392, 511959275, 517740883, 523502998,
    529245404, 534967884, 540670223, 546352205, 552013618, 557654248,
    563273883, 568872310, 574449320, 580004702, 585538248, 591049748,
    596538995, 602005783, 607449906, 612871159, 618269338, 623644239,
    628995660, 634323400, 639627258, 644907034, 650162530, 655393548,
    660599890, 665781362, 670937767, 676068911, 681174602, 686254647,
    691308855, 696337036, 701339000, 706314559, 711263525, 716185713,
    721080937, 725949013, 730789757, 735602987, 740388522, 745146182,
    749875788, 754577161, 759250125, 763894504, 768510122, 773096806,
    777654384, 782182683, 786681534, 791150767, 795590213, 799999706,
    804379079, 808728167, 813046808, 817334838, 821592095, 825818421,
    830013654, 834177638, 838310216, 842411232, 846480531, 850517961,
    854523370, 858496606, 862437520, 866345964, 870221790, 874064853,
    877875009, 881652112, 885396022, 889106597, 892783698, 896427186,
    900036924, 903612776, 907154608, 910662286, 914135678, 917574653,
    920979082, 924348837, 927683790, 930983817, 934248793, 937478595,
    940673101, 943832191, 946955747, 950043650, 953095785, 956112036,
    959092290, 962036435, 964944360, 967815955, 970651112, 973449725,
    976211688, 978936898, 981625251, 984276646, 986890984, 989468165,
    992008094, 994510675, 996975812, 999403415, 1001793390, 1004145648,
    1006460100, 1008736660, 1010975242, 1013175761, 1015338134, 1017462281,
    1019548121, 1021595575, 1023604567, 1025575020, 1027506862, 1029400018,
    1031254418, 1033069992, 1034846671, 1036584389, 1038283080, 1039942680,
    1041563127, 1043144360, 1044686319, 1046188946, 1047652185, 1049075980,
    1050460278, 1051805027, 1053110176, 1054375676, 1055601479, 1056787540,
    1057933813, 1059040255, 1060106826, 1061133483, 1062120190, 1063066909,
    1063973603, 1064840240, 1065666786, 1066453210, 1067199483, 1067905576,
    1068571464, 1069197120, 1069782521, 1070327646, 1070832474, 1071296985,
    1071721163, 1072104991, 1072448455, 1072751542, 1073014240, 1073236540,
    1073418433, 1073559913, 1073660973, 1073721611, 1073741824
};

/* 2 pi in Q28: converts the 22-bit sub-step offset (2^-32 turn units) into radians in Q32. */
#define MEC_TWO_PI_Q28 ((int32_t)1686629713)
/* 2 pi / 3 in Q28: delta / 3 without a division (no divide instruction on Cortex-M0+). */
#define MEC_TWO_PI_3_Q28 ((int32_t)562209904)

void mec_sincos(mec_bangle_t angle, int32_t *sin_q30, int32_t *cos_q30)
{
    const uint32_t quadrant = angle >> 30;
    const uint32_t r = angle & 0x3FFFFFFFu;
    const uint32_t idx = (r + (1u << 21)) >> 22; /* nearest table point, 0..256 */
    /* r < 2^30 and idx << 22 <= 2^30, so both fit in int32_t and the offset is in [-2^21, 2^21) */
    const int32_t d = (int32_t)r - (int32_t)(idx << 22);
    const int32_t delta_q32 = (int32_t)mec_rshr_s64(mec_mul_s32_s64(d, MEC_TWO_PI_Q28), 28u);
    const int32_t delta3_q32 = (int32_t)mec_rshr_s64(mec_mul_s32_s64(d, MEC_TWO_PI_3_Q28), 28u);
    const int32_t s0 = mec_sin_table_q30[idx];
    const int32_t c0 = mec_sin_table_q30[256u - idx];
    int32_t t;
    int32_t s;
    int32_t c;

    t = s0 + (int32_t)mec_rshr_s64(mec_mul_s32_s64(delta3_q32, c0), 32u);
    t = c0 - (int32_t)mec_rshr_s64(mec_mul_s32_s64(delta_q32, t), 33u);
    s = s0 + (int32_t)mec_rshr_s64(mec_mul_s32_s64(delta_q32, t), 32u);

    t = c0 - (int32_t)mec_rshr_s64(mec_mul_s32_s64(delta3_q32, s0), 32u);
    t = s0 + (int32_t)mec_rshr_s64(mec_mul_s32_s64(delta_q32, t), 33u);
    c = c0 - (int32_t)mec_rshr_s64(mec_mul_s32_s64(delta_q32, t), 32u);

    /* angle = quadrant * 90 deg + x: rotate (sin x, cos x) by whole quarter turns, exactly. */
    switch (quadrant) {
    case 0u:
        *sin_q30 = s;
        *cos_q30 = c;
        break;
    case 1u:
        *sin_q30 = c;
        *cos_q30 = -s;
        break;
    case 2u:
        *sin_q30 = -s;
        *cos_q30 = -c;
        break;
    default:
        *sin_q30 = -c;
        *cos_q30 = s;
        break;
    }
}

int32_t mec_sin_q30(mec_bangle_t angle)
{
    int32_t s;
    int32_t c;
    mec_sincos(angle, &s, &c);
    return s;
}

int32_t mec_cos_q30(mec_bangle_t angle)
{
    int32_t s;
    int32_t c;
    mec_sincos(angle, &s, &c);
    return c;
}
