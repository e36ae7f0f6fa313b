// 2x2 max pooling, stride 2 (Fast Reactive Grasping section III-C-1; design.md section 5; `sim::pool::PoolUnit`).
//
// All planes in parallel, one input pixel per cycle, H x W cycles. The first read (pixel 0) is
// issued in the start cycle, which is the previous layer's last cycle, so pixel 0 is on the
// read buses in the unit's first cycle; pixel i + 1 is read while pixel i is processed. The
// unit keeps the maximum of the current horizontal pair and, on even rows, a line of W / 2
// pair maxima (distributed RAM); on odd rows the second pixel of a pair completes a 2x2
// window, which is written that cycle. Outputs come in raster order: the write address is a
// counter.

module pool_unit #(
    parameter W = 88,
    parameter AW = 13,
    parameter PLANES = 12,
    parameter WW = 7,
    parameter HW = 7
) (
    input  wire                clk,
    input  wire                rst,
    input  wire                start,
    input  wire [2:0]          start_src,
    input  wire [2:0]          start_dst,
    input  wire [HW-1:0]       start_h,
    input  wire [WW-1:0]       start_w,
    input  wire [8*PLANES-1:0] bus,
    output wire                last,
    output reg  [2:0]          src,
    output wire [PLANES-1:0]   rd_planes,
    output wire [AW-1:0]       rd_addr,
    output reg  [2:0]          dst,
    output wire [PLANES-1:0]   wr_planes,
    output wire [AW-1:0]       wr_addr,
    output wire [8*PLANES-1:0] wr_data
);
    reg busy;
    reg [HW-1:0] h, y;
    reg [WW-1:0] w, x;
    reg [AW-1:0] rd_next, wr_count;
    reg [8*PLANES-1:0] pair;
    (* ram_style = "distributed" *) reg [8*PLANES-1:0] line [0:W/2-1];

    assign last = busy && y == h - 1'b1 && x == w - 1'b1;

    wire [WW-2:0] pair_i = x[WW-1:1];
    wire [8*PLANES-1:0] stored = line[pair_i];
    wire [8*PLANES-1:0] pair_max, window_max;
    genvar p;
    generate
        for (p = 0; p < PLANES; p = p + 1) begin : g_max
            wire [7:0] a = pair[8*p +: 8];
            wire [7:0] b = bus[8*p +: 8];
            wire [7:0] m = (a > b) ? a : b;
            wire [7:0] c = stored[8*p +: 8];
            assign pair_max[8*p +: 8] = m;
            assign window_max[8*p +: 8] = (c > m) ? c : m;
        end
    endgenerate

    wire odd_x = x[0];
    wire odd_y = y[0];
    wire wr = busy && odd_x && odd_y;
    wire rd_run = busy && !last;

    assign rd_planes = (start || rd_run) ? {PLANES{1'b1}} : {PLANES{1'b0}};
    assign rd_addr = start ? {AW{1'b0}} : rd_next;
    assign wr_planes = wr ? {PLANES{1'b1}} : {PLANES{1'b0}};
    assign wr_addr = wr_count;
    assign wr_data = window_max;

    always @(posedge clk) begin
        if (busy) begin
            if (!odd_x) pair <= bus;
            else if (!odd_y) line[pair_i] <= pair_max;
        end
    end

    always @(posedge clk) begin
        if (rst) begin
            busy <= 1'b0;
        end else if (start) begin
`ifndef SYNTHESIS
            if (busy && !last) begin
                $display("FAIL: pool layer started while busy");
                $finish;
            end
`endif
            src <= start_src;
            dst <= start_dst;
            h <= start_h;
            w <= start_w;
            busy <= 1'b1;
            x <= 0;
            y <= 0;
            rd_next <= 1;
            wr_count <= 0;
        end else if (busy) begin
            if (last) busy <= 1'b0;
            if (x == w - 1'b1) begin
                x <= 0;
                y <= y + 1'b1;
            end else begin
                x <= x + 1'b1;
            end
            if (rd_run) rd_next <= rd_next + 1'b1;
            if (wr) wr_count <= wr_count + 1'b1;
        end
    end
endmodule
