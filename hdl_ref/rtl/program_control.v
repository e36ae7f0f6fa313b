// Program control (Fast Reactive Grasping section III-C and Fig. 4; design.md section 5; `sim::control` and
// `sim::program`): a state machine that walks the fixed nine-layer program.
//
// Layer program (image H x W; step i > 0 reads working bank (i - 1) % 2 and writes working
// bank i % 2, conv1 reads the selected camera bank):
//   0 conv1 3->12 ReLU  1 conv2 12->12 ReLU  2 pool1  3 pool2  4 conv3 12->12 ReLU at H/4 x W/4
//   5 up1  6 up2  7 conv4 12->6 ReLU  8 conv5 6->1 (logit)
// - A convolution layer is one pass per output feature. Before each pass the control waits
//   (`stall`) until the shadow weight register is full; the cycle it sees it full is the
//   pass's first cycle, in which it swaps the registers and starts the convolution unit.
// - In the last cycle of a layer (`*_last`, registered decodes of the busy unit's counters)
//   it moves to the next layer and, for a pooling or upsampling layer, starts that unit in
//   the same cycle so that its first read address is latched at the same edge. A convolution
//   layer after it begins waiting on the next cycle.
// Banks: 0..CAM_BANKS-1 camera, CAM_BANKS and CAM_BANKS + 1 the two working banks.

module program_control #(
    parameter W = 88,
    parameter H = 72,
    parameter CAM_BANKS = 5,
    parameter WW = 7,
    parameter HW = 7
) (
    input  wire          clk,
    input  wire          rst,
    input  wire          start,
    input  wire [2:0]    camera,
    input  wire          shadow_full,
    input  wire          conv_last,
    input  wire          pool_last,
    input  wire          up_last,
    output wire          running,
    output wire          done,
    output reg  [3:0]    step,
    output reg  [3:0]    pass,
    output reg           stall,
    output reg           swap,
    output reg           pass_done,
    output reg           layer_done,
    output reg           conv_start,
    output reg           pool_start,
    output reg           up_start,
    // Parameters of the unit started this cycle.
    output wire [3:0]    start_cin,
    output wire          start_relu,
    output wire [2:0]    start_src,
    output wire [2:0]    start_dst,
    output wire [HW-1:0] start_h,
    output wire [WW-1:0] start_w
);
    localparam S_IDLE = 3'd0, S_WAIT = 3'd1, S_CONV = 3'd2, S_POOL = 3'd3, S_UP = 3'd4,
               S_DONE = 3'd5;
    localparam K_CONV = 2'd0, K_POOL = 2'd1, K_UP = 2'd2;
    localparam STEPS = 9;

    reg [2:0] state, nstate;
    reg [3:0] nstep, npass;
    reg [2:0] cam;

    assign running = state == S_WAIT || state == S_CONV || state == S_POOL || state == S_UP;
    assign done = state == S_DONE;

    // The layer program: kind, input planes, output features, ReLU, size scale (log2).
    function [1:0] kind_of(input [3:0] s);
        case (s)
            4'd2, 4'd3: kind_of = K_POOL;
            4'd5, 4'd6: kind_of = K_UP;
            default: kind_of = K_CONV;
        endcase
    endfunction
    function [3:0] cin_of(input [3:0] s);
        case (s)
            4'd0: cin_of = 4'd3;
            4'd8: cin_of = 4'd6;
            default: cin_of = 4'd12;
        endcase
    endfunction
    function [3:0] cout_of(input [3:0] s);
        case (s)
            4'd7: cout_of = 4'd6;
            4'd8: cout_of = 4'd1;
            default: cout_of = 4'd12;
        endcase
    endfunction
    function [1:0] scale_of(input [3:0] s);
        case (s)
            4'd3, 4'd6: scale_of = 2'd1;
            4'd4, 4'd5: scale_of = 2'd2;
            default: scale_of = 2'd0;
        endcase
    endfunction

    // Decode the parameters for the layer entered (or continued) this cycle.
    assign start_cin = cin_of(nstep);
    assign start_relu = nstep != 4'd8;
    assign start_src = nstep == 4'd0 ? cam : CAM_BANKS + {2'd0, ~nstep[0]};
    assign start_dst = CAM_BANKS + {2'd0, nstep[0]};
    assign start_h = H >> scale_of(nstep);
    assign start_w = W >> scale_of(nstep);

    always @* begin
        nstate = state;
        nstep = step;
        npass = pass;
        stall = 1'b0;
        swap = 1'b0;
        pass_done = 1'b0;
        layer_done = 1'b0;
        conv_start = 1'b0;
        pool_start = 1'b0;
        up_start = 1'b0;
        case (state)
            S_WAIT: begin
                if (shadow_full) begin
                    swap = 1'b1;
                    conv_start = 1'b1;
                    nstate = S_CONV;
                end else begin
                    stall = 1'b1;
                end
            end
            S_CONV: begin
                if (conv_last) begin
                    pass_done = 1'b1;
                    if (pass + 4'd1 < cout_of(step)) begin
                        nstate = S_WAIT;
                        npass = pass + 4'd1;
                    end else begin
                        layer_done = 1'b1;
                    end
                end
            end
            S_POOL: layer_done = pool_last;
            S_UP: layer_done = up_last;
            default: ;
        endcase
        if (layer_done) begin
            nstep = step + 4'd1;
            npass = 4'd0;
            if (nstep == STEPS) begin
                nstate = S_DONE;
            end else begin
                case (kind_of(nstep))
                    K_POOL: begin
                        pool_start = 1'b1;
                        nstate = S_POOL;
                    end
                    K_UP: begin
                        up_start = 1'b1;
                        nstate = S_UP;
                    end
                    default: nstate = S_WAIT;
                endcase
            end
        end
    end

    always @(posedge clk) begin
        if (rst) begin
            state <= S_IDLE;
            step <= 4'd0;
            pass <= 4'd0;
            cam <= 3'd0;
        end else if (start && !running) begin
            state <= S_WAIT;
            step <= 4'd0;
            pass <= 4'd0;
            cam <= camera;
        end else begin
            state <= nstate;
            step <= nstep;
            pass <= npass;
        end
    end
endmodule
